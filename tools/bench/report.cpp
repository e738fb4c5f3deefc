#include "report.h"

#include <fmt/format.h>

namespace occwm::bench {

namespace {
constexpr const char* kOps[] = {"observe", "predict", "step", "rollout_step", "rollout6"};

std::string ms(const nlohmann::json& obj, const std::string& op, const char* stat) {
  if (!obj.is_object() || !obj.contains(op + "_ms")) return "-";
  return fmt::format("{:.2f}", obj[op + "_ms"][stat].get<double>());
}
}  // namespace

void add_ratios(nlohmann::json& run) {
  const auto& rt = run["runtime"];
  const auto& pt = run["pytorch"];
  if (pt.is_null()) {
    run["ratio"] = nullptr;
    return;
  }
  nlohmann::json ratio = nlohmann::json::object();
  for (const char* op : kOps) {
    const std::string key = std::string(op) + "_ms_p50";
    if (rt.contains(key) && pt.contains(key) && pt[key].get<double>() > 0)
      ratio[op] = rt[key].get<double>() / pt[key].get<double>();
  }
  run["ratio"] = ratio;
}

std::string to_markdown(const nlohmann::json& r) {
  std::string out;
  const auto& m = r["model"];
  out += fmt::format("model {} ({}, {}), {} bytes, load {:.2f} ms (p50)\n",
                     m["path"].get<std::string>(), m["preset"].get<std::string>(),
                     m["variant"].get<std::string>(), m["file_bytes"].get<long long>(),
                     m["load_ms"]["p50"].get<double>());
  out += fmt::format("machine: {} ({} logical CPUs; {}), {}\n",
                     r["machine"]["cpu"].get<std::string>(), r["machine"]["logical_cpus"].get<int>(),
                     r["machine"]["isa"].get<std::string>(), r["machine"]["os"].get<std::string>());
  out += fmt::format("build: occwm {} {}, {}\n", r["build"]["version"].get<std::string>(),
                     r["build"]["build_type"].get<std::string>(),
                     r["build"]["compiler"].get<std::string>());
  out += fmt::format("fairness: {}\n\n", r["fairness"].get<std::string>());
  out +=
      "| threads | op | runtime p50 ms | p90 | p99 | PyTorch p50 ms | p90 | runtime / PyTorch |\n"
      "|---:|---|---:|---:|---:|---:|---:|---:|\n";
  for (const auto& run : r["runs"]) {
    for (const char* op : kOps) {
      const auto& rt = run["runtime"];
      const auto& pt = run["pytorch"];
      const bool has_ratio = run["ratio"].is_object() && run["ratio"].contains(op);
      out += fmt::format("| {} | {} | {} | {} | {} | {} | {} | {} |\n", run["threads"].get<int>(),
                         op, ms(rt, op, "p50"), ms(rt, op, "p90"), ms(rt, op, "p99"),
                         ms(pt, op, "p50"), ms(pt, op, "p90"),
                         has_ratio ? fmt::format("{:.3f}", run["ratio"][op].get<double>()) : "-");
    }
  }
  out += "\n";
  for (const auto& run : r["runs"]) {
    out += fmt::format("threads {}: ISA {}, arena {:.1f} MiB\n", run["threads"].get<int>(),
                       run["runtime"]["isa"].get<std::string>(),
                       run["runtime"]["arena_bytes"].get<double>() / (1024.0 * 1024.0));
  }
  out += fmt::format("peak RSS {:.1f} MiB\n", r["peak_rss_bytes"].get<double>() / (1024.0 * 1024.0));
  return out;
}

}  // namespace occwm::bench
