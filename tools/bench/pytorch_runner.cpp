#include "pytorch_runner.h"

#include <unistd.h>

#include <cstdlib>

#include "child_process.h"

namespace occwm::bench {

namespace fs = std::filesystem;

const std::vector<std::string>& unset_for_pytorch() {
  static const std::vector<std::string> names = {"OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE"};
  return names;
}

std::vector<std::string> python_child_environment(const fs::path& python_path, int threads) {
  // Fairness: the OpenBLAS overrides of this machine are removed for this command only; the thread
  // count is the script's --threads, so stray OpenMP/BLAS settings must not override it.
  std::vector<std::string> drop = unset_for_pytorch();
  for (const char* k : {"OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "PYTHONPATH"})
    drop.emplace_back(k);
  std::string path = python_path.string();
  if (const char* pp = std::getenv("PYTHONPATH"); pp != nullptr && *pp != '\0')
    path.append(":").append(pp);
  return environment_without(drop,
                             {"PYTHONPATH=" + path, "OMP_NUM_THREADS=" + std::to_string(threads)});
}

nlohmann::json run_pytorch(const PytorchRequest& req) {
  const bool own_dir = req.work_dir.empty();
  const fs::path dir = own_dir ? fs::temp_directory_path() /
                                     ("occwm-bench-" + std::to_string(::getpid()) + "-pytorch")
                               : req.work_dir;
  fs::create_directories(dir);
  const fs::path out_json = dir / ("pytorch-" + req.mode + ".json");
  std::vector<std::string> args = {req.python.string(),
                                   req.script.string(),
                                   "--export",
                                   req.export_dir.string(),
                                   "--sequence",
                                   req.sequence.string(),
                                   "--threads",
                                   std::to_string(req.threads),
                                   "--warmup",
                                   std::to_string(req.warmup),
                                   "--reps",
                                   std::to_string(req.reps),
                                   "--mode",
                                   req.mode,
                                   "--json",
                                   out_json.string()};
  if (!req.check_out.empty()) {
    args.push_back("--check-out");
    args.push_back(req.check_out.string());
  }
  const std::vector<std::string> env = python_child_environment(req.python_path, req.threads);
  try {
    nlohmann::json j = run_child_json(args, env, out_json, "the PyTorch benchmark");
    if (own_dir) fs::remove_all(dir);
    return j;
  } catch (...) {
    if (own_dir) fs::remove_all(dir);
    throw;
  }
}

}  // namespace occwm::bench
