// occwm bench: latency of the runtime per operation, with a thread sweep, and in the same run the
// PyTorch reference executing the same weights on the same inputs (tools/bench,
// docs/benchmarks.md).
#include <spdlog/spdlog.h>

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.h"
#include "occwm/file_io.h"
#include "occwm/model.h"
#include "occwm/sequence.h"
#include "occwm/synth/generator.h"
#include "pytorch_runner.h"
#include "report.h"
#include "runtime_bench.h"
#include "system_info.h"

#ifndef OCCWM_SOURCE_DIR
#define OCCWM_SOURCE_DIR "."
#endif

namespace occwm::cli {
namespace {

namespace fs = std::filesystem;

struct BenchArgs {
  std::string model;
  std::string sequence;
  std::string reference;  // PyTorch export dir
  std::string python = "/usr/bin/python3";
  std::string source_dir;
  std::vector<int> threads = {1, 2};
  int warmup = 3;
  int reps = 20;
  int load_reps = 5;
  bool no_pytorch = false;
  std::string load = "map";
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

// Without --sequence: one deterministic synthetic scene, generated in memory (synth seed 1,
// enough frames for the window and the rollouts), written to a temporary file only for the
// PyTorch side, which reads a file.
constexpr int kGeneratedFrames = 40;

struct BenchScene {
  Sequence seq;
  std::string path;       // for the PyTorch side
  std::string described;  // the report's "sequence"
  fs::path temp;          // removed at the end (generated scenes only)
  ~BenchScene() {
    std::error_code ec;
    if (!temp.empty()) fs::remove(temp, ec);
  }
};

void bench_scene(const BenchArgs& a, bool need_file, BenchScene& s) {
  if (!a.sequence.empty()) {
    s.seq = read_sequence(a.sequence);
    s.path = a.sequence;
    s.described = a.sequence;
    return;
  }
  synth::SynthOptions o;
  o.frames = kGeneratedFrames;
  s.seq = synth::generate_scene(1, "bench_scene", "bench", o);
  s.described = "generated in memory: synthetic scene, seed 1, " +
                std::to_string(kGeneratedFrames) + " frames";
  spdlog::info("bench: no --sequence; {}", s.described);
  if (need_file) {
    s.temp = fs::temp_directory_path() /
             ("occwm-bench-" + std::to_string(static_cast<long>(::getpid())) + ".occseq");
    write_sequence(s.temp, s.seq);
    s.path = s.temp.string();
  }
}

void run_bench(const BenchArgs& a) {
  const fs::path model_path = a.model;
  const auto model = Model::load(model_path, load_options(a.load));
  nlohmann::json report;
  report["machine"] = bench::to_json(bench::machine_info());
  report["build"] = bench::to_json(bench::build_info());
  const auto& info = model->info();
  report["model"] = {
      {"path", model_path.string()},
      {"name", info.name},
      {"preset", info.preset},
      {"variant", model->graph().world.variant + (model->graph().has_geo_head ? "-geo" : "")},
      {"file_bytes", fs::file_size(model_path)},
      {"load_ms", bench::to_json(bench::time_model_load(model_path, a.load_reps))}};
  fs::path reference = a.reference.empty() ? default_reference(model_path) : fs::path(a.reference);
  const bool with_pytorch = !a.no_pytorch && !reference.empty();
  BenchScene scene;
  bench_scene(a, with_pytorch, scene);
  const Sequence& seq = scene.seq;
  report["sequence"] = scene.described;
  report["warmup"] = a.warmup;
  report["reps"] = a.reps;

  if (!a.no_pytorch && reference.empty()) {
    spdlog::warn(
        "bench: no reference export found beside {} (give --reference DIR); PyTorch skipped",
        model_path.string());
  }
  std::string fairness =
      "PyTorch: eval mode, no_grad, the full-window forward each step (as OccWorld), same thread "
      "count; its command runs with";
  for (const auto& v : bench::unset_for_pytorch()) fairness += " " + v;
  fairness += " unset (this process keeps them)";
  report["fairness"] = with_pytorch ? fairness : "PyTorch not run";
  report["runs"] = nlohmann::json::array();
  for (int t : a.threads) {
    spdlog::info("bench: runtime, {} thread(s)", t);
    bench::RuntimeBenchOptions opts;
    opts.threads = t;
    opts.warmup = a.warmup;
    opts.reps = a.reps;
    nlohmann::json run;
    run["threads"] = t;
    run["runtime"] = bench::to_json(bench::run_runtime_bench(model, seq, opts));
    run["pytorch"] = nullptr;
    if (with_pytorch) {
      spdlog::info("bench: PyTorch reference, {} thread(s)", t);
      bench::PytorchRequest req;
      req.python = a.python;
      req.script = source_dir(a) / "benchmarks" / "pytorch_bench.py";
      req.python_path = source_dir(a) / "tools" / "python";
      req.export_dir = reference;
      req.sequence = scene.path;
      req.threads = t;
      req.warmup = a.warmup;
      req.reps = a.reps;
      nlohmann::json pt = bench::run_pytorch(req);
      nlohmann::json flat = pt["config"];
      for (const char* op : {"observe", "predict", "rollout_step", "rollout6"}) {
        const std::string key = std::string(op) + "_ms";
        flat[key] = pt[key];
        flat[key + "_p50"] = pt[key]["p50"];
      }
      run["pytorch"] = flat;
    }
    bench::add_ratios(run);
    report["runs"].push_back(run);
  }
  report["runtime"] = report["runs"][0]["runtime"];
  report["pytorch"] = report["runs"][0]["pytorch"];
  report["ratio"] = report["runs"][0]["ratio"];
  report["peak_rss_bytes"] = bench::peak_rss_bytes();
  if (!a.json_out.empty()) {
    write_file_atomic(a.json_out, report.dump(2) + "\n");
  }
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
  cmd->add_option("--threads", a->threads, "Thread counts to sweep")
      ->delimiter(',')
      ->capture_default_str()
      ->check(CLI::Range(1, 256));
  cmd->add_option("--warmup", a->warmup, "Untimed runs before each operation")
      ->capture_default_str()
      ->check(CLI::Range(0, 1000));
  cmd->add_option("--reps", a->reps, "Timed runs per operation (rollout6: a third)")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  cmd->add_option("--load-reps", a->load_reps, "Timed model loads")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  cmd->add_option("--python", a->python, "Interpreter with PyTorch")->capture_default_str();
  cmd->add_option("--source-dir", a->source_dir,
                  "Repository root (benchmarks/pytorch_bench.py, tools/python); default "
                  "$OCCWM_SOURCE_DIR or the build's source tree");
  cmd->add_flag("--no-pytorch", a->no_pytorch, "Time the runtime only");
  cmd->add_flag("--json", a->json, "Print the report as JSON");
  cmd->add_option("--json-out", a->json_out, "Also write the JSON report to this file");
  cmd->callback([a] { run_bench(*a); });
}

}  // namespace occwm::cli
