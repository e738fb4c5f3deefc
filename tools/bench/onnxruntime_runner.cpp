#include "onnxruntime_runner.h"

#include "child_process.h"
#include "pytorch_runner.h"

namespace occwm::bench {

namespace fs = std::filesystem;

namespace {

fs::path package_dir(const OrtRequest& req) {
  return req.source_dir / "benchmarks" / "onnxruntime";
}

std::vector<std::string> python_env(const OrtRequest& req, int threads) {
  return python_child_environment(req.source_dir / "tools" / "python", threads);
}

}  // namespace

std::string onnxruntime_unavailable(const OrtRequest& req) {
  if (find_in_path("node").empty()) return "node (Node.js) is not on PATH";
  if (!fs::exists(package_dir(req) / "node_modules" / "onnxruntime-node" / "package.json"))
    return "onnxruntime-node is not installed in " + package_dir(req).string() +
           " (scripts/install-bench-extras.sh)";
  const fs::path probe = req.work_dir / "onnx-probe.json";
  try {
    run_child_json({req.python.string(), "-c",
                    "import json, sys, onnx; json.dump({'onnx': onnx.__version__}, "
                    "open(sys.argv[1], 'w'))",
                    probe.string()},
                   python_env(req, 1), probe, "import onnx");
  } catch (const std::exception&) {
    return "Python's onnx package is missing (apt-get install python3-onnx, or "
           "scripts/install-bench-extras.sh)";
  }
  return "";
}

nlohmann::json export_onnx(const OrtRequest& req) {
  const fs::path out = req.work_dir / "onnx";
  fs::create_directories(out);
  const fs::path done = req.work_dir / "onnx-export.json";
  return run_child_json(
      {req.python.string(), (req.source_dir / "benchmarks" / "onnx_export.py").string(), "--export",
       req.export_dir.string(), "--sequence", req.sequence.string(), "--out", out.string(),
       "--threads", std::to_string(req.threads), "--json", done.string()},
      python_env(req, req.threads), done, "the ONNX export");
}

nlohmann::json run_onnxruntime(const OrtRequest& req) {
  const fs::path out_json = req.work_dir / ("onnxruntime-" + std::to_string(req.threads) + ".json");
  const fs::path node = find_in_path("node");
  std::vector<std::string> drop = {"OMP_NUM_THREADS"};
  const std::vector<std::string> env = environment_without(drop, {});
  return run_child_json(
      {node.string(), (package_dir(req) / "ort_bench.mjs").string(), "--dir",
       (req.work_dir / "onnx").string(), "--threads", std::to_string(req.threads), "--warmup",
       std::to_string(req.warmup), "--reps", std::to_string(req.reps), "--json", out_json.string()},
      env, out_json, "the ONNX Runtime benchmark");
}

}  // namespace occwm::bench
