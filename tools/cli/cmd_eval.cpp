// occwm eval: score the baselines under the next-state / autoregressive protocols, or score
// forecast sequence files against ground truth.
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>

#include "commands.h"
#include "occwm/eval/baselines.h"
#include "occwm/eval/protocol.h"
#include "occwm/eval/report.h"
#include "occwm/sequence.h"

namespace occwm::cli {
namespace {

namespace fs = std::filesystem;

struct EvalArgs {
  std::string baseline;
  std::string pred;
  std::string data;
  std::string task;
  std::string region = "whole";
  std::string split = "val";
  bool json = false;
  int threads = 0;
};

void run_eval(const EvalArgs& a, bool split_given, bool task_given) {
  const eval::Region region = eval::parse_region(a.region);
  eval::EvalOptions opts;
  opts.threads = a.threads;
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
  } else {
    if (!task_given)
      throw std::invalid_argument("eval: --baseline needs --task next|autoregressive");
    const eval::Task task = eval::parse_task(a.task);
    const auto factory = eval::baseline_factory(a.baseline);
    const auto files = eval::resolve_data_files(a.data, a.split, split_given);
    result = eval::evaluate_files(factory, files, task, region, opts);
  }
  if (a.json) {
    std::printf("%s\n", eval::to_json(result).dump(2).c_str());
  } else {
    std::printf("%s", eval::to_markdown(result).c_str());
  }
}

}  // namespace

void register_eval(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "eval", "Evaluate a baseline (next-state / autoregressive protocol) or score forecast files");
  auto a = std::make_shared<EvalArgs>();
  auto* baseline = cmd->add_option("--baseline", a->baseline, "copy-last | pose-warp")
                       ->check(CLI::IsMember({"copy-last", "pose-warp"}));
  auto* pred = cmd->add_option("--pred", a->pred,
                               "Forecast sequence file(s) (a file or directory) to score");
  baseline->excludes(pred);
  cmd->add_option("--data", a->data,
                  "Ground truth: a synth output directory (DIR/<split>/), a directory of .occseq "
                  "or one file")
      ->required();
  auto* task = cmd->add_option("--task", a->task, "next | autoregressive (with --baseline)")
                   ->check(CLI::IsMember({"next", "autoregressive"}));
  cmd->add_option("--region", a->region, "whole | view (in the target frame's in-view mask)")
      ->check(CLI::IsMember({"whole", "view"}))
      ->capture_default_str();
  auto* split =
      cmd->add_option("--split", a->split, "Split directory under --data")->capture_default_str();
  cmd->add_flag("--json", a->json, "Print one JSON object instead of markdown tables");
  cmd->add_option("--threads", a->threads, "Threads over scenes (0 = all cores)")
      ->check(CLI::NonNegativeNumber);
  cmd->callback([a, baseline, pred, split, task] {
    if (baseline->count() == 0 && pred->count() == 0) {
      throw std::invalid_argument("eval: give --baseline copy-last|pose-warp or --pred FILES");
    }
    run_eval(*a, split->count() > 0, task->count() > 0);
  });
}

}  // namespace occwm::cli
