// Runs the PyTorch reference's side of the benchmark (benchmarks/pytorch_bench.py) as a child
// process and reads its JSON. Fairness is configured here, for that command only: the child's
// environment lacks OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE (set on the project's machines; with
// them OpenBLAS runs about 2.7x slower on one thread), and it gets the same thread count.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace occwm::bench {

struct PytorchRequest {
  std::filesystem::path python = "/usr/bin/python3";
  std::filesystem::path script;       // benchmarks/pytorch_bench.py
  std::filesystem::path python_path;  // tools/python (prepended to PYTHONPATH)
  std::filesystem::path export_dir;   // the reference export of the same weights
  std::filesystem::path sequence;
  std::string mode = "full";        // full (forward_full over the window) or streaming
  std::filesystem::path check_out;  // when set: the reference outputs at the check point go here
  std::filesystem::path work_dir;   // the child's JSON and log (default: a temporary directory)
  int threads = 1, warmup = 3, reps = 20;
};

// The environment variables removed from the child's environment.
const std::vector<std::string>& unset_for_pytorch();

// The environment of a Python child of the bench: this one without unset_for_pytorch() and any
// thread-count override, PYTHONPATH = python_path (+ the caller's), OMP_NUM_THREADS = threads.
std::vector<std::string> python_child_environment(const std::filesystem::path& python_path,
                                                  int threads);

// Runs the script and returns its JSON; throws std::runtime_error with the child's exit status
// and the tail of its output when it fails.
nlohmann::json run_pytorch(const PytorchRequest& req);

}  // namespace occwm::bench
