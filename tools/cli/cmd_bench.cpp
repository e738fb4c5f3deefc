// occwm bench: latency of the runtime per operation, with a thread sweep, and in the same run the
// PyTorch reference executing the same weights on the same inputs (docs/benchmarks.md). The
// command parses its flags into a bench::BenchPlan; tools/bench runs it (harness.h).
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "harness.h"
#include "occwm/file_io.h"
#include "plan.h"
#include "report.h"

#ifndef OCCWM_SOURCE_DIR
#define OCCWM_SOURCE_DIR "."
#endif

namespace occwm::cli {
namespace {

namespace fs = std::filesystem;

// The plan's counts and switches are bound to the flags directly; paths and the load mode are
// resolved in run().
struct BenchArgs {
  bench::BenchPlan plan;
  std::string model, sequence, reference, source_dir, load = "map";
  std::string python = "/usr/bin/python3";
  bool json = false;
  std::string json_out;
};

// The reference export beside the model: M.occwm -> M/ (models/ ships both), if it exists.
fs::path default_reference(const fs::path& model) {
  fs::path dir = model;
  dir.replace_extension();
  return fs::exists(dir / "model.json") ? dir : fs::path{};
}

fs::path source_dir(const BenchArgs& a) {
  if (!a.source_dir.empty()) return a.source_dir;
  if (const char* env = std::getenv("OCCWM_SOURCE_DIR")) return env;
  return OCCWM_SOURCE_DIR;
}

void run(const BenchArgs& a) {
  bench::BenchPlan plan = a.plan;
  plan.model = a.model;
  plan.load = load_options(a.load);
  plan.sequence = a.sequence;
  plan.reference = a.reference.empty() ? default_reference(a.model) : fs::path(a.reference);
  plan.python = a.python;
  plan.source_dir = source_dir(a);
  const nlohmann::json report = bench::run_bench(plan);
  if (!a.json_out.empty()) write_file_atomic(a.json_out, report.dump(2) + "\n");
  if (a.json) {
    std::printf("%s\n", report.dump(2).c_str());
  } else {
    std::printf("%s", bench::to_markdown(report).c_str());
  }
}

}  // namespace

void register_bench(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "bench", "Latency per operation (runtime and the PyTorch reference side by side)");
  auto a = std::make_shared<BenchArgs>();
  cmd->add_option("--model", a->model, "The .occwm model file")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--sequence", a->sequence,
                  "A .occseq sequence (at least window + 8 frames); default: a synthetic scene "
                  "generated in memory (seed 1, 40 frames)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--reference", a->reference,
                  "The PyTorch reference export of the same weights (default: the model path "
                  "without .occwm, when it holds model.json)");
  add_load_option(cmd, a->load);
  cmd->add_option("--precision", a->plan.precision,
                  "The runtime's operands: fp32, or bf16 (fp32 sums; AVX512_BF16 where the CPU has "
                  "it); the other engines stay fp32")
      ->check(CLI::IsMember({"fp32", "bf16"}));
  cmd->add_option("--world-model", a->plan.world_model,
                  "The runtime session's world model: auto (what the model's forecast needs: off "
                  "for a geometry head that forecasts without tokens, else on), on, off")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "on", "off"}));
  cmd->add_option("--threads", a->plan.threads, "Thread counts to sweep")
      ->delimiter(',')
      ->capture_default_str()
      ->check(CLI::Range(1, 256));
  cmd->add_option("--warmup", a->plan.warmup, "Untimed runs before each operation")
      ->capture_default_str()
      ->check(CLI::Range(0, 1000));
  cmd->add_option("--reps", a->plan.reps, "Timed runs per operation (rollout6: a third)")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  cmd->add_option("--load-reps", a->plan.load_reps, "Timed model loads")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  cmd->add_option("--python", a->python, "Interpreter with PyTorch")->capture_default_str();
  cmd->add_option("--source-dir", a->source_dir,
                  "Repository root (benchmarks/pytorch_bench.py, tools/python); default "
                  "$OCCWM_SOURCE_DIR or the build's source tree");
  cmd->add_flag("--no-pytorch", a->plan.no_pytorch,
                "Time the runtime only (PyTorch and ONNX Runtime need the reference export)");
  cmd->add_flag("--no-onnxruntime", a->plan.no_onnxruntime, "Skip ONNX Runtime");
  cmd->add_flag("--json", a->json, "Print the report as JSON");
  cmd->add_option("--json-out", a->json_out, "Also write the JSON report to this file");
  cmd->callback([a] { run(*a); });
}

}  // namespace occwm::cli
