// Runs a benchmark side (PyTorch, ONNX Runtime) as a child process: its stdout and stderr go to a
// log file, and the JSON it writes to a file is returned. The engines compared with the runtime
// run in their own processes so that their threads, allocators and environment are theirs.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace occwm::bench {

// The current environment without the variables named in `drop`, with `add` ("KEY=value") after.
std::vector<std::string> environment_without(const std::vector<std::string>& drop,
                                             const std::vector<std::string>& add);

// Runs argv[0] (a path; not looked up in PATH) with `argv` and `env`, waits, and parses the JSON
// file `json_out`. Throws std::runtime_error naming `what`, the exit status and the tail of the
// child's output when it cannot start, fails, or writes no JSON.
nlohmann::json run_child_json(const std::vector<std::string>& argv,
                              const std::vector<std::string>& env,
                              const std::filesystem::path& json_out, const std::string& what);

// The first executable named `name` in $PATH, or an empty path.
std::filesystem::path find_in_path(const std::string& name);

}  // namespace occwm::bench
