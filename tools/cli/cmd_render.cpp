// occwm render: shaded voxel views of sequence frames as PNG.
#include <spdlog/spdlog.h>

#include <chrono>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.h"
#include "occwm/classes.h"
#include "occwm/render/render.h"
#include "occwm/sequence.h"

namespace occwm::cli {
namespace {

struct RenderArgs {
  std::string sequence;
  std::vector<std::size_t> frames;
  std::size_t frame = 0;
  std::string out = "out.png";
  bool frustum = false;
  bool no_legend = false;
  bool no_labels = false;
  int size = 480;
  double azimuth = render::RenderOptions{}.azimuth_deg;
  double elevation = render::RenderOptions{}.elevation_deg;
  std::vector<std::string> hide;
  bool observed = false;
};

std::uint8_t class_by_name(const std::string& name) {
  for (int id = 1; id <= kPerson; ++id) {
    const ClassEntry c = class_entry(id);
    if (c.name == name || std::to_string(c.id) == name) return c.id;
  }
  throw std::runtime_error("render: --hide: unknown class \"" + name + "\"");
}

void run_render(const RenderArgs& a, bool frame_given, bool frames_given) {
  const auto t0 = std::chrono::steady_clock::now();
  const Sequence seq = read_sequence(a.sequence);
  std::vector<std::size_t> positions;
  if (frames_given) {
    positions = a.frames;
  } else if (frame_given) {
    positions = {a.frame};
  } else {
    positions = {0};
  }
  if (seq.frames.empty()) throw std::runtime_error(a.sequence + ": the sequence has no frames");
  render::RenderOptions opts;
  opts.size = a.size;
  opts.frustum = a.frustum;
  opts.legend = !a.no_legend;
  opts.labels = !a.no_labels;
  opts.azimuth_deg = a.azimuth;
  opts.elevation_deg = a.elevation;
  for (const auto& h : a.hide) opts.hidden[class_by_name(h)] = true;
  render::Image img = render::render_frames(seq, positions, opts, a.sequence);
  if (a.observed) {
    // The observation channel below the ground truth, the same frames from the same viewpoint.
    Sequence obs = seq;
    bool any = false;
    for (Frame& f : obs.frames) {
      any = any || !f.observed.empty();
      if (!f.observed.empty()) f.labels = f.observed;
    }
    if (!any) {
      throw std::runtime_error(a.sequence +
                               ": --observed: the sequence has no observation channel (generate "
                               "it with occwm synth --observer view|mono)");
    }
    opts.legend = false;
    const std::vector<render::TitledImage> rows = {
        {"ground truth", std::move(img)},
        {"observed", render::render_frames(obs, positions, opts, a.sequence)}};
    img = render::stack_titled(rows);
  }
  render::write_png(a.out, img);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  spdlog::info("wrote {} ({}x{}, {} frame(s), {:.0f} ms)", a.out, img.width, img.height,
               positions.size(), ms);
}

}  // namespace

void register_render(CLI::App& app) {
  auto* cmd = app.add_subcommand("render", "Render sequence frames as a shaded voxel view (PNG)");
  auto a = std::make_shared<RenderArgs>();
  // No CLI11 existence check: a missing file goes through the reader's IoError like every
  // other unreadable file.
  cmd->add_option("--sequence", a->sequence, "Sequence file (.occseq)")->required();
  auto* frames = cmd->add_option("--frames", a->frames,
                                 "Frame positions (0-based, in file order), drawn side by side")
                     ->delimiter(',');
  auto* frame = cmd->add_option("--frame", a->frame, "One frame position (0-based; default 0)");
  frames->excludes(frame);
  cmd->add_option("--out", a->out, "Output PNG")->capture_default_str();
  cmd->add_flag("--frustum", a->frustum, "Draw the camera frustum (to 1.5 m)");
  cmd->add_option("--size", a->size, "Panel size in pixels (each frame is size x size)")
      ->capture_default_str()
      ->check(CLI::Range(16, 8192));
  cmd->add_flag("--no-legend", a->no_legend, "Leave out the class legend");
  cmd->add_flag("--observed", a->observed,
                "Below the ground truth, what the robot observed (the observation channel)");
  cmd->add_flag("--no-labels", a->no_labels, "Leave out the frame labels");
  cmd->add_option("--azimuth", a->azimuth, "Viewer azimuth around the height axis (degrees)")
      ->capture_default_str();
  cmd->add_option("--elevation", a->elevation, "Viewer elevation above horizontal (degrees)")
      ->capture_default_str()
      ->check(CLI::Range(-89.0, 90.0));
  cmd->add_option("--hide", a->hide, "Classes not drawn, by name or id (e.g. ceiling,wall)")
      ->delimiter(',');
  cmd->callback([a, frame, frames] { run_render(*a, frame->count() > 0, frames->count() > 0); });
}

}  // namespace occwm::cli
