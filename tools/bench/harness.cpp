#include "harness.h"

#include <spdlog/spdlog.h>

#include <filesystem>
#include <stdexcept>
#include <string>

#include "checks.h"
#include "occwm/model.h"
#include "occwm/model_graph.h"
#include "onnxruntime_runner.h"
#include "pytorch_runner.h"
#include "report.h"
#include "runtime_bench.h"
#include "scene.h"
#include "system_info.h"

namespace occwm::bench {

namespace fs = std::filesystem;

namespace {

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

}  // namespace

nlohmann::json run_bench(const BenchPlan& a) {
  const fs::path model_path = a.model;
  const auto model = Model::load(model_path, a.load);
  nlohmann::json report;
  report["machine"] = to_json(machine_info());
  report["build"] = to_json(build_info());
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
                     {"load_ms", to_json(time_model_load(model_path, a.load_reps))}};
  const fs::path& reference = a.reference;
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
  OrtRequest ort;
  ort.python = a.python;
  ort.source_dir = a.source_dir;
  ort.export_dir = reference;
  ort.work_dir = work.path;
  ort.warmup = a.warmup;
  ort.reps = a.reps;
  std::string ort_skip = a.no_onnxruntime ? "--no-onnxruntime" : pytorch_skip;
  if (ort_skip.empty() && aligned)
    ort_skip = "aligned model: the ONNX export covers the token world model only";
  if (ort_skip.empty()) ort_skip = onnxruntime_unavailable(ort);

  BenchScene scene;
  load_scene(a, with_pytorch, scene);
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
      report["onnx_export"] = export_onnx(ort);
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
  for (const auto& v : unset_for_pytorch()) fairness += " " + v;
  fairness +=
      " unset (this process keeps them); ONNX Runtime: CPU execution provider, graph optimisation "
      "level all, one inter-op thread";
  report["fairness"] = with_pytorch ? fairness : "PyTorch not run";
  report["runs"] = nlohmann::json::array();
  nlohmann::json checks = nlohmann::json::object();
  for (std::size_t ti = 0; ti < a.threads.size(); ++ti) {
    const int t = a.threads[ti];
    spdlog::info("bench: runtime ({}), {} thread(s)", a.precision, t);
    RuntimeBenchOptions opts;
    opts.threads = t;
    opts.precision = a.precision == "bf16" ? Precision::kBf16 : Precision::kFp32;
    if (a.world_model != "auto") opts.world_model = world_on;
    opts.warmup = a.warmup;
    opts.reps = a.reps;
    nlohmann::json run;
    run["threads"] = t;
    run["runtime"] = to_json(run_runtime_bench(model, seq, opts));
    run["pytorch"] = nullptr;
    if (with_pytorch) {
      PytorchRequest req;
      req.python = a.python;
      req.script = a.source_dir / "benchmarks" / "pytorch_bench.py";
      req.python_path = a.source_dir / "tools" / "python";
      req.export_dir = reference;
      req.sequence = scene.path;
      req.work_dir = work.path;
      req.threads = t;
      req.warmup = a.warmup;
      req.reps = a.reps;
      if (ti == 0) req.check_out = work.path;
      spdlog::info("bench: PyTorch full window, {} thread(s)", t);
      run["pytorch"] = flatten_pytorch(run_pytorch(req));
      if (ti == 0) {
        checks["runtime"] = runtime_check(model, seq, work.path, opts.precision);
        log_check("runtime", checks["runtime"]);
      }
      if (streaming_skip.empty()) {
        spdlog::info("bench: PyTorch streaming, {} thread(s)", t);
        req.mode = "streaming";
        req.check_out.clear();
        run["pytorch_streaming"] = flatten_pytorch(run_pytorch(req));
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
      nlohmann::json o = run_onnxruntime(ort);
      for (const char* e : {"onnxruntime", "onnxruntime_streaming"}) {
        run[e] = o[e];
        if (!engine_ran(run[e])) continue;  // a geometry head has no streaming graph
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
    add_ratios(run);
    report["runs"].push_back(run);
  }
  for (const char* e : kEngines) report[e] = report["runs"][0][e];
  report["ratio"] = report["runs"][0]["ratio"];
  report["ratio_to"] = report["runs"][0]["ratio_to"];
  report["checks"] = checks;
  report["peak_rss_bytes"] = peak_rss_bytes();
  return report;
}

}  // namespace occwm::bench
