// Runs the ONNX Runtime side of `occwm bench` as child processes: benchmarks/onnx_export.py
// exports the reference export to ONNX once (with the bench's inputs and the PyTorch outputs at
// the check point), then benchmarks/onnxruntime/ort_bench.mjs (onnxruntime-node, CPU execution
// provider) checks and times the full-window and the streaming graphs per thread count.
// Optional: scripts/install-bench-extras.sh installs it; without it the bench says why it skipped.
#pragma once

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

namespace occwm::bench {

struct OrtRequest {
  std::filesystem::path python = "/usr/bin/python3";
  std::filesystem::path source_dir;  // benchmarks/, tools/python
  std::filesystem::path export_dir;  // the reference export of the same weights
  std::filesystem::path sequence;
  std::filesystem::path work_dir;  // the ONNX files, inputs and logs
  int threads = 1, warmup = 3, reps = 20;
};

// Why ONNX Runtime cannot run here ("" when it can): node missing from PATH, onnxruntime-node not
// installed under benchmarks/onnxruntime, or Python's onnx package missing.
std::string onnxruntime_unavailable(const OrtRequest& req);

// Writes the ONNX graphs and inputs into req.work_dir / "onnx" (once per bench); returns the
// export's summary (opset, torch and onnx versions, LayerNorms given an affine).
nlohmann::json export_onnx(const OrtRequest& req);

// Times both graphs at req.threads: {"onnxruntime": {...}, "onnxruntime_streaming": {...}}, each
// with its check against the PyTorch reference and observe/predict/rollout_step/rollout6 timings.
nlohmann::json run_onnxruntime(const OrtRequest& req);

}  // namespace occwm::bench
