// occwm eval: score a model (the C++ runtime) and/or the baselines under the next-state /
// autoregressive protocols (the first window of each scene, or with --sliding every window on a
// stride), or score forecast sequence files against ground truth.
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.h"
#include "occwm/eval/baselines.h"
#include "occwm/eval/model_forecaster.h"
#include "occwm/eval/protocol.h"
#include "occwm/eval/report.h"
#include "occwm/model.h"
#include "occwm/sequence.h"

namespace occwm::cli {
namespace {

namespace fs = std::filesystem;

struct EvalArgs {
  std::string model;
  std::vector<std::string> baselines;
  std::string pred;
  std::string data;
  std::string task;
  std::string region = "whole";
  std::string split = "val";
  bool json = false;
  int threads = 0;
  std::string load = "map";
  bool sliding = false;
  int stride = 0;
  bool ablation = false;
};

// One result: its JSON object or tables. Several (a model and baselines): JSON {"results": [...]}
// with the first (the model when given) also at the top level, so its keys read like one result.
void print_results(const std::vector<eval::EvalResult>& results, bool json) {
  if (json) {
    nlohmann::json j = eval::to_json(results.front());
    if (results.size() > 1) {
      j["results"] = nlohmann::json::array();
      for (const auto& r : results) j["results"].push_back(eval::to_json(r));
    }
    std::printf("%s\n", j.dump(2).c_str());
    return;
  }
  for (const auto& r : results) std::printf("%s", eval::to_markdown(r).c_str());
}

// --sliding / --stride: only for the protocols (--model, --baseline), stride >= 0 and only with
// --sliding.
void check_window_args(const EvalArgs& a, bool stride_given) {
  if (!a.pred.empty() && (a.sliding || stride_given)) {
    throw std::invalid_argument(
        "eval: --sliding/--stride apply to the protocols (--model, --baseline), not to --pred "
        "(forecast files are scored frame by frame)");
  }
  if (stride_given && !a.sliding) {
    throw std::invalid_argument("eval: --stride needs --sliding");
  }
  if (a.stride < 0) {
    throw std::invalid_argument(
        "eval: --stride must be >= 0 (0: 16 for next, 12 for autoregressive), not " +
        std::to_string(a.stride));
  }
}

void run_eval(const EvalArgs& a, bool split_given, bool task_given) {
  const eval::Region region = eval::parse_region(a.region);
  eval::EvalOptions opts;
  opts.threads = a.threads;
  opts.sliding = a.sliding;
  opts.stride = a.stride;
  eval::EvalResult result;
  if (!a.pred.empty()) {
    if (task_given) throw std::invalid_argument("eval: --task applies to --baseline, not --pred");
    const auto pred = list_sequence_files(a.pred);
    if (pred.empty()) throw std::runtime_error(a.pred + ": no .occseq files");
    const auto gt = eval::resolve_data_files(a.data, a.split, split_given);
    result =
        eval::score_prediction_files(pred, gt, region, fs::path(a.pred).filename().string(), opts);
    if (result.frames_evaluated == 0) {
      throw std::runtime_error(a.pred + ": the forecast files hold no frames to score");
    }
    print_results({result}, a.json);
    return;
  }
  if (!task_given)
    throw std::invalid_argument("eval: --model/--baseline need --task next|autoregressive");
  const eval::Task task = eval::parse_task(a.task);
  const auto files = eval::resolve_data_files(a.data, a.split, split_given);
  std::vector<eval::EvalResult> results;
  if (!a.model.empty()) {
    const auto model = Model::load(a.model, load_options(a.load));
    const std::string name =
        model->info().name.empty() ? fs::path(a.model).stem().string() : model->info().name;
    results.push_back(
        eval::evaluate_files(eval::model_factory(model, name, 1), files, task, region, opts));
    if (a.ablation) {
      // The model without its world model (SessionParams::world_model = false): for an aligned
      // model the vote through its prior, for a geometry head its warp alone.
      results.push_back(eval::evaluate_files(
          eval::model_factory(model, name + " (ablation)", 1, false), files, task, region, opts));
    }
  }
  for (const auto& b : a.baselines)
    results.push_back(eval::evaluate_files(eval::baseline_factory(b), files, task, region, opts));
  print_results(results, a.json);
}
}  // namespace

void register_eval(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "eval", "Evaluate a baseline (next-state / autoregressive protocol) or score forecast files");
  auto a = std::make_shared<EvalArgs>();
  auto* model = cmd->add_option("--model", a->model, "A .occwm model file run by the C++ runtime")
                    ->check(CLI::ExistingFile);
  auto* baseline =
      cmd->add_option("--baseline", a->baselines,
                      "copy-last | pose-warp | history-vote | motion (repeatable; beside --model)")
          ->check(CLI::IsMember({"copy-last", "pose-warp", "history-vote", "motion"}));
  auto* pred = cmd->add_option("--pred", a->pred,
                               "Forecast sequence file(s) (a file or directory) to score");
  baseline->excludes(pred);
  model->excludes(pred);
  cmd->add_option("--data", a->data,
                  "Ground truth: a synth output directory (DIR/<split>/), a directory of .occseq "
                  "or one file")
      ->required();
  auto* task = cmd->add_option("--task", a->task, "next | autoregressive (with --baseline)")
                   ->check(CLI::IsMember({"next", "autoregressive"}));
  cmd->add_option("--region", a->region,
                  "whole | view (in the target frame's in-view mask) | unseen (known to no "
                  "observed history frame, after the warp) | dynamic (a person there in the "
                  "target or in a history frame)")
      ->check(CLI::IsMember({"whole", "view", "unseen", "dynamic"}))
      ->capture_default_str();
  auto* split =
      cmd->add_option("--split", a->split, "Split directory under --data")->capture_default_str();
  cmd->add_flag("--json", a->json, "Print one JSON object instead of markdown tables");
  add_load_option(cmd, a->load);
  cmd->add_option("--threads", a->threads, "Threads over scenes (0 = all cores)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--ablation", a->ablation,
                "With --model: also the model without its world model (SessionParams::world_model "
                "= false; an aligned model's vote through its prior)")
      ->needs(model);
  cmd->add_flag("--sliding", a->sliding,
                "Every window on a stride over all frames of each scene, not only the first");
  auto* stride = cmd->add_option(
      "--stride", a->stride,
      "Window stride with --sliding (0 = the task's default: 16 next, 12 autoregressive)");
  cmd->callback([a, model, baseline, pred, split, task, stride] {
    if (model->count() == 0 && baseline->count() == 0 && pred->count() == 0) {
      throw std::invalid_argument(
          "eval: give --model FILE, --baseline copy-last|pose-warp|history-vote|motion or --pred "
          "FILES");
    }
    check_window_args(*a, stride->count() > 0);
    run_eval(*a, split->count() > 0, task->count() > 0);
  });
}

}  // namespace occwm::cli
