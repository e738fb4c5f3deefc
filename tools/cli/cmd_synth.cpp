// occwm synth: writes a synthetic split (DIR/train, DIR/val, DIR/index.json).
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "commands.h"
#include "occwm/synth/dataset.h"

namespace occwm::cli {
namespace {

std::string clock_text(double seconds) {
  const auto s = static_cast<long>(seconds + 0.5);
  char buf[32];
  if (s >= 3600) {
    std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", s / 3600, (s / 60) % 60, s % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%02ld:%02ld", s / 60, s % 60);
  }
  return buf;
}

// Progress on stderr: a redrawn bar on a terminal, a line every ~10% (or minute) otherwise.
class ProgressBar {
 public:
  explicit ProgressBar(bool quiet) : quiet_(quiet), tty_(::isatty(::fileno(stderr)) != 0) {}

  void update(int done, int total) {
    if (quiet_) return;
    const double elapsed = seconds();
    const double eta = done > 0 ? elapsed * (total - done) / done : 0.0;
    if (tty_) {
      constexpr int kWidth = 30;
      const int fill = total > 0 ? done * kWidth / total : kWidth;
      std::string bar(static_cast<std::size_t>(fill), '#');
      bar.resize(kWidth, '.');
      std::fprintf(stderr, "\rsynth [%s] %d/%d scenes  elapsed %s  eta %s ", bar.c_str(), done,
                   total, clock_text(elapsed).c_str(), clock_text(eta).c_str());
      if (done == total) std::fputc('\n', stderr);
      std::fflush(stderr);
      return;
    }
    const int step = std::max(1, total / 10);
    if (done == total || done % step == 0 || elapsed - last_line_ >= 60.0) {
      last_line_ = elapsed;
      std::fprintf(stderr, "synth: %d/%d scenes, elapsed %s, eta %s\n", done, total,
                   clock_text(elapsed).c_str(), clock_text(eta).c_str());
    }
  }

  double seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  bool quiet_;
  bool tty_;
  double last_line_ = 0.0;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
};

// A track name: <split>[-<observer>][-drift][-people], e.g. mini-view, mini-mono-drift,
// mini-people (observer gt when none is named).
void apply_track(const std::string& track, std::string& split, synth::ObserverOptions& o,
                 bool& people) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  for (;;) {
    const auto dash = track.find('-', start);
    parts.push_back(
        track.substr(start, dash == std::string::npos ? std::string::npos : dash - start));
    if (dash == std::string::npos) break;
    start = dash + 1;
  }
  const auto bad = [&track] {
    return std::invalid_argument("synth: track \"" + track +
                                 "\" is not <split>[-<observer>][-drift][-people] (e.g. "
                                 "mini-view, mini-mono-drift, mini-people)");
  };
  if (parts.size() < 2) throw bad();
  split = parts[0];
  (void)synth::split_sizes(split);  // names the split choices when wrong
  o.kind = synth::ObserverKind::Gt;
  std::size_t i = 1;
  if (parts[i] == "gt" || parts[i] == "view" || parts[i] == "mono")
    o.kind = synth::parse_observer(parts[i++]);
  if (i < parts.size() && parts[i] == "drift") {
    o.drift = true;
    ++i;
  }
  if (i < parts.size() && parts[i] == "people") {
    people = true;
    ++i;
  }
  if (i != parts.size() ||
      (o.kind == synth::ObserverKind::Gt && !o.drift && !people && parts[1] != "gt")) {
    throw bad();
  }
}

}  // namespace

void register_synth(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "synth", "Generate the synthetic benchmark: procedural rooms and exploration trajectories");
  struct Args {
    std::string split = "tiny";
    std::uint64_t seed = 0;
    std::string out;
    int threads = 0;
    int frames = 100;
    std::string grid = "world";
    std::string lattice = "frame";
    double scene_voxel = synth::SynthOptions{}.scene_voxel;
    int zstd_level = WriteOptions{}.zstd_level;
    bool quiet = false;
    std::string observer = "gt";
    bool drift = false;
    double mono_error_scale = 1.0;
    std::string track;
    std::string only;
    bool people = false;
  };
  auto args = std::make_shared<Args>();
  auto* split =
      cmd->add_option("--split", args->split, "tiny (4/2 scenes), mini (64/16) or full (537/137)")
          ->capture_default_str();
  cmd->add_option("--seed", args->seed, "Dataset seed")->capture_default_str();
  cmd->add_option("--out", args->out, "Output directory (train/, val/, index.json)")->required();
  cmd->add_option("--threads", args->threads, "Worker threads (0: all cores)")
      ->capture_default_str();
  cmd->add_option("--frames", args->frames, "Frames per scene")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  cmd->add_option("--grid", args->grid,
                  "Local grid placement: world (axis-aligned, as the real data) or yaw (turns "
                  "with the camera)")
      ->capture_default_str()
      ->check(CLI::IsMember({"world", "yaw"}));
  cmd->add_option("--lattice", args->lattice,
                  "Local grid lattice: frame (every frame voxelised on its own unsnapped, "
                  "camera-derived lattice, as the real data) or shared (origins on the world's "
                  "0.08 m lattice: every frame an exact crop of one scene-wide volume)")
      ->capture_default_str()
      ->check(CLI::IsMember({"frame", "shared"}));
  cmd->add_option("--scene-voxel", args->scene_voxel,
                  "Voxel of the scene volumes in metres (0.08 divided by 1..8; each output voxel "
                  "owns (0.08 / v)^3 of them)")
      ->capture_default_str()
      ->check(CLI::Range(0.01, 0.08));
  cmd->add_option("--zstd-level", args->zstd_level, "Compression level of the .occseq files")
      ->capture_default_str()
      ->check(CLI::Range(1, 22));
  auto* observer =
      cmd->add_option("--observer", args->observer,
                      "What the robot observes beside the ground truth: gt (the ground truth "
                      "itself), view (a depth camera: each frame's own ray cast), mono (a "
                      "monocular occupancy network: every voxel labelled, with its errors)")
          ->capture_default_str()
          ->check(CLI::IsMember({"gt", "view", "mono"}));
  auto* drift = cmd->add_flag("--odometry-drift", args->drift,
                              "Observed poses drift from the true ones as visual odometry does");
  cmd->add_option("--mono-error-scale", args->mono_error_scale,
                  "mono: scale of every error (1: EmbodiedOcc's input quality, 0.9: RoboOcc's)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 4.0));
  auto* people = cmd->add_flag("--people", args->people,
                               "0-3 people walking in every room (class person appended to the "
                               "class table; frames record their time)");
  auto* track = cmd->add_option("--track", args->track,
                                "A named track instead of --split/--observer/--odometry-drift/"
                                "--people: <split>[-<observer>][-drift][-people], e.g. "
                                "mini-view, mini-mono, mini-mono-drift, mini-people");
  track->excludes(observer)->excludes(drift)->excludes(split)->excludes(people);
  cmd->add_option("--only", args->only,
                  "Write only this part of the split (the same scenes as in the whole split)")
      ->check(CLI::IsMember({"train", "val"}));
  cmd->add_flag("--quiet", args->quiet, "No progress output");
  cmd->callback([args, track] {
    synth::ObserverOptions obs;
    obs.kind = synth::parse_observer(args->observer);
    obs.drift = args->drift;
    bool with_people = args->people;
    if (track->count() > 0) apply_track(args->track, args->split, obs, with_people);
    obs.mono.error_scale = args->mono_error_scale;
    synth::DatasetOptions o;
    o.split = args->split;
    o.seed = args->seed;
    o.threads = args->threads;
    o.zstd_level = args->zstd_level;
    o.scene.frames = args->frames;
    o.scene.yaw_aligned_grid = args->grid == "yaw";
    o.scene.shared_lattice = args->lattice == "shared";
    o.scene.scene_voxel = args->scene_voxel;
    o.scene.observer = obs;
    o.scene.people = with_people;
    o.only_part = args->only;
    ProgressBar bar(args->quiet);
    const auto r = synth::write_dataset(args->out, o,
                                        [&bar](int done, int total) { bar.update(done, total); });
    std::fprintf(stderr, "synth: wrote %d scenes (%.1f MB) to %s in %s (%.1f s wall)\n", r.scenes,
                 static_cast<double>(r.bytes) / 1e6, args->out.c_str(),
                 clock_text(r.seconds).c_str(), r.seconds);
  });
}

}  // namespace occwm::cli
