// What a benchmark report says about where it ran: machine, build, process memory.
#pragma once

#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

namespace occwm::bench {

struct MachineInfo {
  std::string cpu_model;  // /proc/cpuinfo "model name" (or the architecture when absent)
  int logical_cpus = 0;
  std::string isa;  // the vector extensions the CPU reports (avx2, avx512f, ...)
  std::string os;   // uname: sysname release machine
};

struct BuildInfo {
  std::string compiler;
  std::string build_type;
  std::string version;
};

MachineInfo machine_info();
BuildInfo build_info();

// Peak resident set size of this process so far, in bytes (getrusage ru_maxrss).
int64_t peak_rss_bytes();

nlohmann::json to_json(const MachineInfo& m);
nlohmann::json to_json(const BuildInfo& b);

}  // namespace occwm::bench
