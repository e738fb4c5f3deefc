// occwm bench: latency of the runtime per operation, with a thread sweep, and in the same run the
// PyTorch reference executing the same weights on the same inputs (tools/bench,
// docs/benchmarks.md).
#include <spdlog/spdlog.h>

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "commands.h"
#include "occwm/file_io.h"
#include "occwm/model.h"
#include "occwm/sequence.h"
#include "occwm/synth/generator.h"
#include "onnxruntime_runner.h"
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
  bool no_onnxruntime = false;
  std::string load = "map";
  std::string precision = "fp32";
  std::string world_model = "auto";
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

// A temporary directory for the engines' exports, inputs and logs, removed at the end.
struct WorkDir {
  fs::path path =
      fs::temp_directory_path() / ("occwm-bench-" + std::to_string(static_cast<long>(::getpid())));
  WorkDir() { fs::create_directories(path); }
  ~WorkDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

nlohmann::json skipped(const std::string& reason) { return {{"skipped", reason}}; }

constexpr const char* kEngineOps[] = {"observe", "encode", "predict", "rollout_step", "rollout6"};

// `<op>_ms_p50` beside each `<op>_ms`, as the runtime's object has them. Every other engine's
// observe is its tokenizer on one frame, so it is also its `encode`.
void add_p50(nlohmann::json& engine) {
  if (engine.contains("observe_ms")) engine["encode_ms"] = engine["observe_ms"];
  for (const char* op : kEngineOps) {
    const std::string key = std::string(op) + "_ms";
    if (engine.contains(key)) engine[key + "_p50"] = engine[key]["p50"];
  }
}

// A PyTorch result flattened as the runtime's: config keys, `<op>_ms` and `<op>_ms_p50`.
nlohmann::json flatten_pytorch(const nlohmann::json& pt) {
  nlohmann::json flat = pt["config"];
  if (pt.contains("check")) flat["check"] = pt["check"];
  for (const char* op : kEngineOps) {
    const std::string key = std::string(op) + "_ms";
    if (pt.contains(key)) flat[key] = pt[key];
  }
  add_p50(flat);
  return flat;
}

template <typename T>
std::vector<T> read_raw(const fs::path& p, std::size_t n) {
  std::vector<T> v(n);
  std::ifstream in(p, std::ios::binary);
  in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(n * sizeof(T)));
  if (!in || in.gcount() != static_cast<std::streamsize>(n * sizeof(T)))
    throw std::runtime_error("bench: " + p.string() + ": expected " +
                             std::to_string(n * sizeof(T)) + " bytes");
  return v;
}

template <typename A, typename B>
double agreement(const std::vector<A>& a, const std::vector<B>& b) {
  std::size_t same = 0;
  for (std::size_t i = 0; i < a.size(); ++i) same += static_cast<long long>(a[i]) == b[i] ? 1 : 0;
  return a.empty() ? 1.0 : static_cast<double>(same) / static_cast<double>(a.size());
}

// The runtime's first forecast against the reference outputs the PyTorch side wrote.
nlohmann::json runtime_check(const std::shared_ptr<const Model>& model, const Sequence& seq,
                             const fs::path& dir, bool geo, Precision precision) {
  const bool aligned = model->graph().has_aligned;
  const auto rt = bench::runtime_check_forecast(model, seq, precision);
  nlohmann::json c;
  c["classes_agree"] =
      agreement(rt.labels, read_raw<std::uint8_t>(dir / "check_classes.bin", rt.labels.size()));
  if (!geo && !aligned)
    c["codes_agree"] =
        agreement(rt.tokens, read_raw<std::int32_t>(dir / "check_codes.bin", rt.tokens.size()));
  c["against"] = aligned ? "PyTorch AlignedWorld.step over the exact history warp"
                 : geo   ? "PyTorch geometry head (warp of the history, head)"
                         : "PyTorch forward_full over the window";
  return c;
}

void log_check(const std::string& engine, const nlohmann::json& c) {
  const double classes = c["classes_agree"].get<double>();
  const std::string codes =
      c.contains("codes_agree")
          ? fmt::format("codes {:.3f} %, ", 100 * c["codes_agree"].get<double>())
          : std::string();
  const bool ok = classes >= 0.999 && (!c.contains("codes_agree") || c["codes_agree"] >= 0.999);
  const std::string line = fmt::format("bench: check {}: {}classes {:.3f} % agree with {}", engine,
                                       codes, 100 * classes, c["against"].get<std::string>());
  if (ok) {
    spdlog::info("{}", line);
  } else {
    spdlog::warn("{} (below 99.9 %)", line);
  }
}

void run_bench(const BenchArgs& a) {
  const fs::path model_path = a.model;
  const auto model = Model::load(model_path, load_options(a.load));
  nlohmann::json report;
  report["machine"] = bench::to_json(bench::machine_info());
  report["build"] = bench::to_json(bench::build_info());
  const auto& info = model->info();
  const bool geo = model->graph().has_geo_head;
  const bool aligned = model->graph().has_aligned;
  // auto: what the model's users get from a default session (SessionParams::world_model unset:
  // off for a geometry head that forecasts without tokens).
  const bool warp_only = geo && !model->graph().geo.token_input;
  const bool world_on =
      a.world_model == "on" || (a.world_model == "auto" && model->world_model_by_default());
  if (!world_on && !warp_only && !aligned)
    throw std::runtime_error(
        "bench: --world-model off needs a geometry head without token input or an aligned model "
        "(its ablation)");
  if (!world_on)
    spdlog::info(aligned ? "bench: the runtime runs the aligned model's ablation (no world model)"
                         : "bench: the runtime runs without the world model (warp-only head)");

  report["model"] = {{"path", model_path.string()},
                     {"name", info.name},
                     {"preset", info.preset},
                     {"variant", model->graph().world.variant + (geo       ? "-geo"
                                                                 : aligned ? "-aligned"
                                                                           : "")},
                     {"file_bytes", fs::file_size(model_path)},
                     {"load_ms", bench::to_json(bench::time_model_load(model_path, a.load_reps))}};
  fs::path reference = a.reference.empty() ? default_reference(model_path) : fs::path(a.reference);
  const bool with_pytorch = !a.no_pytorch && !reference.empty();
  WorkDir work;

  // Which engines run beside the runtime, and why the others do not.
  std::string no_reference = "no reference export (give --reference DIR)";
  std::string pytorch_skip = a.no_pytorch ? "--no-pytorch" : reference.empty() ? no_reference : "";
  std::string streaming_skip = pytorch_skip;
  if (streaming_skip.empty() && aligned)
    streaming_skip = "aligned model: `pytorch` is its streaming reference (AlignedWorld.step)";
  if (streaming_skip.empty() && geo)
    streaming_skip =
        "geometry-head model: its forecast is the warp of the history and the head, no world-model "
        "state to stream; `pytorch` is that per-step computation";
  bench::OrtRequest ort;
  ort.python = a.python;
  ort.source_dir = source_dir(a);
  ort.export_dir = reference;
  ort.work_dir = work.path;
  ort.warmup = a.warmup;
  ort.reps = a.reps;
  std::string ort_skip = a.no_onnxruntime ? "--no-onnxruntime" : pytorch_skip;
  if (ort_skip.empty() && aligned)
    ort_skip = "aligned model: the ONNX export covers the token world model only";
  if (ort_skip.empty()) ort_skip = bench::onnxruntime_unavailable(ort);

  BenchScene scene;
  bench_scene(a, with_pytorch, scene);
  const Sequence& seq = scene.seq;
  ort.sequence = scene.path;
  report["sequence"] = scene.described;
  report["warmup"] = a.warmup;
  report["reps"] = a.reps;
  if (!pytorch_skip.empty() && !a.no_pytorch)
    spdlog::warn(
        "bench: no reference export found beside {} (give --reference DIR); PyTorch "
        "and ONNX Runtime skipped",
        model_path.string());
  if (ort_skip.empty()) {
    spdlog::info("bench: exporting the reference to ONNX");
    try {
      report["onnx_export"] = bench::export_onnx(ort);
    } catch (const std::exception& e) {
      ort_skip = std::string("the ONNX export failed: ") + e.what();
      spdlog::warn("bench: {}", ort_skip);
    }
  } else if (!a.no_onnxruntime && pytorch_skip.empty()) {
    spdlog::warn("bench: ONNX Runtime skipped: {}", ort_skip);
  }

  std::string fairness =
      "every engine: the same weights, inputs, thread count, warm-up; PyTorch: eval mode, no_grad, "
      "one inter-op thread, its command runs with";
  for (const auto& v : bench::unset_for_pytorch()) fairness += " " + v;
  fairness +=
      " unset (this process keeps them); ONNX Runtime: CPU execution provider, graph optimisation "
      "level all, one inter-op thread";
  report["fairness"] = with_pytorch ? fairness : "PyTorch not run";
  report["runs"] = nlohmann::json::array();
  nlohmann::json checks = nlohmann::json::object();
  for (std::size_t ti = 0; ti < a.threads.size(); ++ti) {
    const int t = a.threads[ti];
    spdlog::info("bench: runtime ({}), {} thread(s)", a.precision, t);
    bench::RuntimeBenchOptions opts;
    opts.threads = t;
    opts.precision = a.precision == "bf16" ? Precision::kBf16 : Precision::kFp32;
    if (a.world_model != "auto") opts.world_model = world_on;
    opts.warmup = a.warmup;
    opts.reps = a.reps;
    nlohmann::json run;
    run["threads"] = t;
    run["runtime"] = bench::to_json(bench::run_runtime_bench(model, seq, opts));
    run["pytorch"] = nullptr;
    if (with_pytorch) {
      bench::PytorchRequest req;
      req.python = a.python;
      req.script = source_dir(a) / "benchmarks" / "pytorch_bench.py";
      req.python_path = source_dir(a) / "tools" / "python";
      req.export_dir = reference;
      req.sequence = scene.path;
      req.work_dir = work.path;
      req.threads = t;
      req.warmup = a.warmup;
      req.reps = a.reps;
      if (ti == 0) req.check_out = work.path;
      spdlog::info("bench: PyTorch full window, {} thread(s)", t);
      run["pytorch"] = flatten_pytorch(bench::run_pytorch(req));
      if (ti == 0) {
        checks["runtime"] = runtime_check(model, seq, work.path, geo, opts.precision);
        log_check("runtime", checks["runtime"]);
      }
      if (streaming_skip.empty()) {
        spdlog::info("bench: PyTorch streaming, {} thread(s)", t);
        req.mode = "streaming";
        req.check_out.clear();
        run["pytorch_streaming"] = flatten_pytorch(bench::run_pytorch(req));
        if (ti == 0) {
          checks["pytorch_streaming"] = run["pytorch_streaming"]["check"];
          log_check("pytorch_streaming", checks["pytorch_streaming"]);
        }
      }
    }
    if (!streaming_skip.empty()) run["pytorch_streaming"] = skipped(streaming_skip);
    if (ort_skip.empty()) {
      spdlog::info("bench: ONNX Runtime, {} thread(s)", t);
      ort.threads = t;
      nlohmann::json o = bench::run_onnxruntime(ort);
      for (const char* e : {"onnxruntime", "onnxruntime_streaming"}) {
        run[e] = o[e];
        if (!bench::engine_ran(run[e])) continue;  // a geometry head has no streaming graph
        add_p50(run[e]);
        if (ti == 0) {
          checks[e] = o[e]["check"];
          log_check(e, checks[e]);
        }
      }
    } else {
      run["onnxruntime"] = skipped(ort_skip);
      run["onnxruntime_streaming"] = skipped(ort_skip);
    }
    bench::add_ratios(run);
    report["runs"].push_back(run);
  }
  for (const char* e : bench::kEngines) report[e] = report["runs"][0][e];
  report["ratio"] = report["runs"][0]["ratio"];
  report["ratio_to"] = report["runs"][0]["ratio_to"];
  report["checks"] = checks;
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
  cmd->add_option("--precision", a->precision,
                  "The runtime's operands: fp32, or bf16 (fp32 sums; AVX512_BF16 where the CPU has "
                  "it); the other engines stay fp32")
      ->check(CLI::IsMember({"fp32", "bf16"}));
  cmd->add_option("--world-model", a->world_model,
                  "The runtime session's world model: auto (off for a geometry head that "
                  "forecasts without tokens, as the default model, else on), on, off")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "on", "off"}));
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
  cmd->add_flag("--no-pytorch", a->no_pytorch,
                "Time the runtime only (PyTorch and ONNX Runtime need the reference export)");
  cmd->add_flag("--no-onnxruntime", a->no_onnxruntime, "Skip ONNX Runtime");
  cmd->add_flag("--json", a->json, "Print the report as JSON");
  cmd->add_option("--json-out", a->json_out, "Also write the JSON report to this file");
  cmd->callback([a] { run_bench(*a); });
}

}  // namespace occwm::cli
