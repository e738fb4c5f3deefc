// occwm predict: run the runtime over one sequence file and write the forecasts as a sequence
// file, a picture of forecast beside ground truth, and the forecast's scores.
//
//   next:            observe frame 0, forecast frame 1 at its pose, observe the real frame 1,
//                    forecast frame 2, ... (teacher forcing, the paper's next-state task)
//   autoregressive:  observe the first --history frames, then one rollout of --steps forecasts
//                    at the recorded future poses (each forecast's tokens fed back)
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.h"
#include "occwm/classes.h"
#include "occwm/eval/model_forecaster.h"
#include "occwm/eval/protocol.h"
#include "occwm/eval/report.h"
#include "occwm/model.h"
#include "occwm/render/render.h"
#include "occwm/sequence.h"
#include "occwm/session.h"

namespace occwm::cli {
namespace {

namespace fs = std::filesystem;

struct PredictArgs {
  std::string model;
  std::string sequence;
  std::string task = "next";
  std::string out;
  int history = 6;
  int steps = 0;  // 0: 16 (next) / 6 (autoregressive)
  int threads = 1;
  std::string load = "map";
  int render_frames = 4;
  int size = 320;
  bool json = false;
};

// What the session is fed: the frame's observation channel (observed labels and believed
// poses, the ground truth where the frame has none); forecasts are scored against the truth.
FramePose pose_of_frame(const Frame& f) { return eval::frame_pose(eval::observed_pose_of(f)); }

void check(const Status& s, const std::string& what) {
  if (!s) throw std::runtime_error(what + ": " + s.message());
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

// Ground truth above, forecast below, for up to n forecast frames spread over the forecast. The
// forecast is drawn where the ground truth is known (what the metrics score): a forecast also
// fills the voxels no camera saw, which would hide the rest of the picture.
render::Image compare_image(const Sequence& gt, const std::vector<std::size_t>& gt_pos, Sequence fc,
                            int n, int size) {
  for (std::size_t i = 0; i < fc.frames.size(); ++i) {
    auto& l = fc.frames[i].labels;
    const auto& g = gt.frames[gt_pos[i]].labels;
    for (std::size_t v = 0; v < l.size(); ++v)
      if (g[v] == kUnknown) l[v] = kUnknown;
  }
  std::vector<std::size_t> pick_fc, pick_gt;
  const std::size_t total = fc.frames.size();
  const std::size_t count = std::min<std::size_t>(static_cast<std::size_t>(n), total);
  for (std::size_t i = 0; i < count; ++i) {
    const std::size_t p = count == 1 ? total - 1 : i * (total - 1) / (count - 1);
    pick_fc.push_back(p);
    pick_gt.push_back(gt_pos[p]);
  }
  render::RenderOptions opts;
  opts.size = size;
  std::vector<render::TitledImage> rows;
  rows.push_back({"ground truth", render::render_frames(gt, pick_gt, opts, "ground truth")});
  opts.legend = false;
  rows.push_back({"forecast", render::render_frames(fc, pick_fc, opts, "forecast")});
  const render::Image img = render::stack_titled(rows);
  return img;
}

void run_predict(const PredictArgs& a) {
  const eval::Task task = eval::parse_task(a.task);
  const bool ar = task == eval::Task::Autoregressive;
  const auto model = Model::load(a.model, load_options(a.load));
  if (!model->has_world_model()) throw std::runtime_error(a.model + ": a tokenizer-only model");
  const Sequence gt = read_sequence(a.sequence);
  const int frames = static_cast<int>(gt.frames.size());
  const int history = ar ? a.history : 1;
  const int steps = a.steps > 0 ? a.steps : (ar ? 6 : 16);
  if (history < 1) throw std::invalid_argument("predict: --history must be at least 1");
  if (history + steps > frames) {
    throw std::runtime_error(a.sequence + ": " + std::to_string(frames) +
                             " frames, the task needs " + std::to_string(history + steps) +
                             " (history " + std::to_string(history) + " + " +
                             std::to_string(steps) + " steps)");
  }
  SessionParams params;
  params.threads = a.threads;
  params.max_rollout = ar ? steps : 1;
  Session session(model, params);
  const std::size_t voxels = static_cast<std::size_t>(model->voxel_count());
  if (gt.grid.voxel_count() != voxels)
    throw std::runtime_error(a.sequence + ": the grid does not match the model's");
  std::vector<std::uint8_t> labels(voxels * static_cast<std::size_t>(ar ? steps : 1));
  // A model whose class table extends the data's forecasts the data's classes (as occwm eval).
  const int data_classes = model->num_classes() > static_cast<int>(gt.classes.size())
                               ? eval::forecast_classes(*model, gt.classes, a.model)
                               : 0;
  std::vector<float> probs(data_classes > 0
                               ? voxels * static_cast<std::size_t>(model->num_classes()) *
                                     static_cast<std::size_t>(ar ? steps : 1)
                               : 0);
  const std::size_t pv = voxels * static_cast<std::size_t>(model->num_classes());
  auto buffers = [&](std::size_t count) {
    ForecastBuffers buf;
    if (data_classes > 0) {
      buf.class_probs = std::span<float>(probs.data(), count * pv);
    } else {
      buf.labels = std::span<std::uint8_t>(labels.data(), count * voxels);
    }
    return buf;
  };
  auto restrict_classes = [&](std::size_t count) {
    if (data_classes == 0) return;
    for (std::size_t i = 0; i < count; ++i)
      eval::argmax_data_classes(std::span<const float>(probs.data() + i * pv, pv),
                                model->num_classes(), data_classes,
                                std::span<std::uint8_t>(labels.data() + i * voxels, voxels));
  };

  Sequence fc;
  fc.scene_id = gt.scene_id;
  fc.split = gt.split;
  fc.source = "occwm predict " + a.task + " with " + fs::path(a.model).filename().string();
  fc.grid = gt.grid;
  fc.classes = gt.classes;
  std::vector<std::size_t> gt_pos;
  std::vector<double> step_ms;

  auto push_forecast = [&](std::size_t target, const std::uint8_t* l) {
    Frame f = gt.frames[target];
    f.labels.assign(l, l + voxels);
    f.in_view.clear();
    // The forecast lies in the grid of the pose the robot believed.
    f.cam_to_world = observed_cam_to_world(f);
    f.grid_to_world = observed_grid_to_world(f);
    f.observed.clear();
    f.observed_cam_to_world.reset();
    f.observed_grid_to_world.reset();
    fc.frames.push_back(std::move(f));
    gt_pos.push_back(target);
  };
  for (int t = 0; t < history; ++t) {
    const Frame& f = gt.frames[static_cast<std::size_t>(t)];
    check(session.observe(observed_labels(f), pose_of_frame(f)),
          "observe frame " + std::to_string(t));
  }
  if (ar) {
    std::vector<FramePose> poses;
    for (int i = 0; i < steps; ++i)
      poses.push_back(pose_of_frame(gt.frames[static_cast<std::size_t>(history + i)]));
    const ForecastBuffers buf = buffers(static_cast<std::size_t>(steps));
    const auto t0 = std::chrono::steady_clock::now();
    check(session.rollout(poses, buf), "rollout");
    step_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    restrict_classes(static_cast<std::size_t>(steps));
    for (int i = 0; i < steps; ++i)
      push_forecast(static_cast<std::size_t>(history + i),
                    labels.data() + static_cast<std::size_t>(i) * voxels);
  } else {
    for (int i = 0; i < steps; ++i) {
      const auto target = static_cast<std::size_t>(history + i);
      const ForecastBuffers buf = buffers(1);
      const auto t0 = std::chrono::steady_clock::now();
      check(session.predict(pose_of_frame(gt.frames[target]), buf),
            "predict frame " + std::to_string(target));
      step_ms.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      restrict_classes(1);
      push_forecast(target, labels.data());
      if (i + 1 < steps) {
        check(session.observe(observed_labels(gt.frames[target]), pose_of_frame(gt.frames[target])),
              "observe frame " + std::to_string(target));
      }
    }
  }

  fs::create_directories(a.out);
  const std::string stem = gt.scene_id.empty() ? fs::path(a.sequence).stem().string() : gt.scene_id;
  const fs::path seq_out = fs::path(a.out) / (stem + "." + a.task + ".occseq");
  write_sequence(seq_out, fc);
  const fs::path png_out = fs::path(a.out) / (stem + "." + a.task + ".png");
  if (a.render_frames > 0)
    render::write_png(png_out, compare_image(gt, gt_pos, fc, a.render_frames, a.size));
  const eval::EvalResult scores =
      eval::score_prediction_files({seq_out}, {fs::path(a.sequence)}, eval::Region::Whole,
                                   model->info().name.empty() ? "model" : model->info().name);
  if (a.json) {
    nlohmann::json j = eval::to_json(scores);
    j["task"] = a.task;
    j["forecasts"] = seq_out.string();
    if (a.render_frames > 0) j["render"] = png_out.string();
    j[ar ? "rollout_ms" : "predict_ms_median"] = ar ? step_ms.front() : median(step_ms);
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf("%s", eval::to_markdown(scores).c_str());
    if (ar) {
      std::printf("rollout of %d steps: %.1f ms (%d threads)\n", steps, step_ms.front(), a.threads);
    } else {
      std::printf("predict: median %.1f ms per forecast over %d (%d threads)\n", median(step_ms),
                  steps, a.threads);
    }
    std::printf("forecasts: %s\n", seq_out.c_str());
    if (a.render_frames > 0) std::printf("render: %s\n", png_out.c_str());
  }
}

}  // namespace

void register_predict(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "predict", "Forecast a sequence with a model: forecasts (.occseq), a render, scores");
  auto a = std::make_shared<PredictArgs>();
  cmd->add_option("--model", a->model, "The .occwm model file")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--sequence", a->sequence, "The .occseq sequence to forecast")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--task", a->task, "next (teacher forced) | autoregressive (one rollout)")
      ->check(CLI::IsMember({"next", "autoregressive"}))
      ->capture_default_str();
  cmd->add_option("--out", a->out, "Output directory")->required();
  cmd->add_option("--history", a->history, "Observed frames before the rollout (autoregressive)")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  cmd->add_option("--steps", a->steps, "Forecasts (default 16 next, 6 autoregressive)")
      ->check(CLI::Range(0, 100000));
  add_load_option(cmd, a->load);
  cmd->add_option("--threads", a->threads, "Kernel threads of the session")
      ->capture_default_str()
      ->check(CLI::Range(1, 256));
  cmd->add_option("--render-frames", a->render_frames, "Forecast frames drawn (0 = no picture)")
      ->capture_default_str()
      ->check(CLI::Range(0, 16));
  cmd->add_option("--size", a->size, "Panel size of the picture in pixels")
      ->capture_default_str()
      ->check(CLI::Range(64, 2048));
  cmd->add_flag("--json", a->json, "Print the scores and paths as JSON");
  cmd->callback([a] { run_predict(*a); });
}

}  // namespace occwm::cli
