#include "system_info.h"

#include <sys/resource.h>
#include <sys/utsname.h>

#include <fstream>
#include <sstream>
#include <thread>
#include <vector>

#ifndef OCCWM_BUILD_TYPE
#define OCCWM_BUILD_TYPE "unknown"
#endif
#ifndef OCCWM_VERSION
#define OCCWM_VERSION "unknown"
#endif

namespace occwm::bench {

namespace {
std::string after_colon(const std::string& line) {
  const auto pos = line.find(':');
  if (pos == std::string::npos) return {};
  const auto start = line.find_first_not_of(" \t", pos + 1);
  return start == std::string::npos ? std::string{} : line.substr(start);
}
}  // namespace

MachineInfo machine_info() {
  MachineInfo m;
  m.logical_cpus = static_cast<int>(std::thread::hardware_concurrency());
  std::ifstream cpuinfo("/proc/cpuinfo");
  std::string line, flags;
  while (std::getline(cpuinfo, line)) {
    if (m.cpu_model.empty() && line.rfind("model name", 0) == 0) m.cpu_model = after_colon(line);
    if (flags.empty() && (line.rfind("flags", 0) == 0 || line.rfind("Features", 0) == 0))
      flags = after_colon(line);
  }
  std::istringstream fs(flags);
  const std::vector<std::string> wanted = {"avx2",        "fma",         "avx512f", "avx512bw",
                                           "avx512_vnni", "avx512_bf16", "asimd",   "sve"};
  std::vector<std::string> present;
  for (std::string f; fs >> f;)
    for (const auto& w : wanted)
      if (f == w) present.push_back(f);
  for (const auto& f : present) m.isa += (m.isa.empty() ? "" : " ") + f;
  utsname u{};
  if (uname(&u) == 0) {
    m.os = std::string(u.sysname) + " " + u.release + " " + u.machine;
    if (m.cpu_model.empty()) m.cpu_model = u.machine;
  }
  return m;
}

BuildInfo build_info() {
  BuildInfo b;
#if defined(__clang__)
  b.compiler = "clang " __clang_version__;
#elif defined(__GNUC__)
  b.compiler = "gcc " __VERSION__;
#else
  b.compiler = "unknown";
#endif
  b.build_type = OCCWM_BUILD_TYPE;
  b.version = OCCWM_VERSION;
  return b;
}

int64_t peak_rss_bytes() {
  rusage ru{};
  if (getrusage(RUSAGE_SELF, &ru) != 0) return 0;
  return static_cast<int64_t>(ru.ru_maxrss) * 1024;  // Linux reports KiB
}

nlohmann::json to_json(const MachineInfo& m) {
  return {{"cpu", m.cpu_model}, {"logical_cpus", m.logical_cpus}, {"isa", m.isa}, {"os", m.os}};
}

nlohmann::json to_json(const BuildInfo& b) {
  return {{"compiler", b.compiler}, {"build_type", b.build_type}, {"version", b.version}};
}

}  // namespace occwm::bench
