#include "pytorch_runner.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

extern char** environ;

namespace occwm::bench {

namespace fs = std::filesystem;

const std::vector<std::string>& unset_for_pytorch() {
  static const std::vector<std::string> names = {"OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE"};
  return names;
}

namespace {

std::vector<std::string> child_environment(const PytorchRequest& req) {
  std::vector<std::string> env;
  std::string python_path = req.python_path.string();
  for (char** e = environ; *e != nullptr; ++e) {
    const std::string kv(*e);
    const std::string key = kv.substr(0, kv.find('='));
    bool drop = false;
    for (const auto& name : unset_for_pytorch()) drop = drop || key == name;
    if (key == "PYTHONPATH") {
      python_path.append(":").append(kv, kv.find('=') + 1, std::string::npos);
      drop = true;
    }
    // The thread count is the script's --threads; stray OpenMP/BLAS settings must not override it.
    if (key == "OMP_NUM_THREADS" || key == "OPENBLAS_NUM_THREADS" || key == "MKL_NUM_THREADS")
      drop = true;
    if (!drop) env.push_back(kv);
  }
  env.push_back("PYTHONPATH=" + python_path);
  env.push_back("OMP_NUM_THREADS=" + std::to_string(req.threads));
  return env;
}

std::string tail(const fs::path& p, size_t max_chars) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  std::string s = ss.str();
  return s.size() > max_chars ? s.substr(s.size() - max_chars) : s;
}

}  // namespace

nlohmann::json run_pytorch(const PytorchRequest& req) {
  const fs::path dir = fs::temp_directory_path() / ("occwm-bench-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path out_json = dir / "pytorch.json", log = dir / "pytorch.log";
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
                                   "--json",
                                   out_json.string()};
  std::vector<std::string> env = child_environment(req);
  std::vector<char*> argv, envp;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  for (auto& e : env) envp.push_back(e.data());
  envp.push_back(nullptr);

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                   0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) {
    fs::remove_all(dir);
    throw std::runtime_error("cannot start " + req.python.string() + ": " + std::strerror(rc));
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || !fs::exists(out_json)) {
    const std::string msg = tail(log, 2000);
    fs::remove_all(dir);
    throw std::runtime_error("the PyTorch benchmark failed (status " + std::to_string(status) +
                             "):\n" + msg);
  }
  std::ifstream in(out_json);
  nlohmann::json j = nlohmann::json::parse(in);
  fs::remove_all(dir);
  return j;
}

}  // namespace occwm::bench
