// What one `occwm bench` run measures (the CLI fills it from its flags, run_bench executes it):
// the model, the scene, the engines beside the runtime, the thread sweep and the repetitions.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "occwm/load_options.h"

namespace occwm::bench {

struct BenchPlan {
  std::filesystem::path model;
  LoadOptions load;
  std::filesystem::path sequence;   // empty: a synthetic scene generated in memory (scene.h)
  std::filesystem::path reference;  // the PyTorch export of the same weights; empty: none
  std::filesystem::path python = "/usr/bin/python3";
  std::filesystem::path source_dir;  // repository root: benchmarks/pytorch_bench.py, tools/python
  std::vector<int> threads = {1, 2};
  int warmup = 3;
  int reps = 20;
  int load_reps = 5;
  bool no_pytorch = false;
  bool no_onnxruntime = false;
  std::string precision = "fp32";    // the runtime's: fp32 | bf16
  std::string world_model = "auto";  // auto | on | off
};

}  // namespace occwm::bench
