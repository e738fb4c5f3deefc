#include "report.h"

#include <fmt/format.h>

namespace occwm::bench {

namespace {
constexpr const char* kOps[] = {"observe", "encode", "predict", "step", "rollout_step", "rollout6"};
constexpr const char* kTitles[] = {"runtime", "PyTorch", "PyTorch streaming", "ONNX Runtime",
                                   "ONNX Runtime streaming"};

std::string ms(const nlohmann::json& obj, const std::string& op, const char* stat) {
  if (!engine_ran(obj) || !obj.contains(op + "_ms")) return "-";
  return fmt::format("{:.2f}", obj[op + "_ms"][stat].get<double>());
}

nlohmann::json ratios(const nlohmann::json& rt, const nlohmann::json& other) {
  nlohmann::json ratio = nlohmann::json::object();
  for (const char* op : kOps) {
    const std::string key = std::string(op) + "_ms_p50";
    if (rt.contains(key) && other.contains(key) && other[key].get<double>() > 0)
      ratio[op] = rt[key].get<double>() / other[key].get<double>();
  }
  return ratio;
}

std::string ratio_cell(const nlohmann::json& run, const char* engine, const char* op) {
  if (!run.contains("ratio_to") || !run["ratio_to"].contains(engine) ||
      !run["ratio_to"][engine].contains(op))
    return "-";
  return fmt::format("{:.3f}", run["ratio_to"][engine][op].get<double>());
}
}  // namespace

bool engine_ran(const nlohmann::json& engine) {
  return engine.is_object() && !engine.contains("skipped");
}

void add_ratios(nlohmann::json& run) {
  const auto& rt = run["runtime"];
  run["ratio"] = engine_ran(run["pytorch"]) ? ratios(rt, run["pytorch"]) : nlohmann::json();
  nlohmann::json to = nlohmann::json::object();
  for (const char* e : kEngines) {
    if (std::string(e) != "runtime" && run.contains(e) && engine_ran(run[e]))
      to[e] = ratios(rt, run[e]);
  }
  run["ratio_to"] = to;
}

std::string to_markdown(const nlohmann::json& r) {
  std::string out;
  const auto& m = r["model"];
  out += fmt::format("model {} ({}, {}), {} bytes, load {:.2f} ms (p50)\n",
                     m["path"].get<std::string>(), m["preset"].get<std::string>(),
                     m["variant"].get<std::string>(), m["file_bytes"].get<long long>(),
                     m["load_ms"]["p50"].get<double>());
  out +=
      fmt::format("machine: {} ({} logical CPUs; {}), {}\n", r["machine"]["cpu"].get<std::string>(),
                  r["machine"]["logical_cpus"].get<int>(), r["machine"]["isa"].get<std::string>(),
                  r["machine"]["os"].get<std::string>());
  out += fmt::format("build: occwm {} {}, {}\n", r["build"]["version"].get<std::string>(),
                     r["build"]["build_type"].get<std::string>(),
                     r["build"]["compiler"].get<std::string>());
  out += fmt::format("fairness: {}\n\n", r["fairness"].get<std::string>());
  out += "p50 ms per operation (runtime also p90 / p99); ratios are runtime p50 / engine p50\n\n";
  out +=
      "| threads | op | runtime | p90 | p99 | PyTorch | PyTorch streaming | ONNX Runtime | ONNX "
      "Runtime streaming | / PyTorch | / PyTorch streaming | / ONNX Runtime | / ONNX Runtime "
      "streaming |\n"
      "|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  for (const auto& run : r["runs"]) {
    for (const char* op : kOps) {
      const auto& rt = run["runtime"];
      const auto get = [&](const char* e) { return run.contains(e) ? run[e] : nlohmann::json(); };
      out += fmt::format(
          "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
          run["threads"].get<int>(), op, ms(rt, op, "p50"), ms(rt, op, "p90"), ms(rt, op, "p99"),
          ms(get("pytorch"), op, "p50"), ms(get("pytorch_streaming"), op, "p50"),
          ms(get("onnxruntime"), op, "p50"), ms(get("onnxruntime_streaming"), op, "p50"),
          ratio_cell(run, "pytorch", op), ratio_cell(run, "pytorch_streaming", op),
          ratio_cell(run, "onnxruntime", op), ratio_cell(run, "onnxruntime_streaming", op));
    }
  }
  out += "\n";
  const auto& first = r["runs"][0];
  for (std::size_t i = 1; i < std::size(kEngines); ++i) {
    const auto e = first.contains(kEngines[i]) ? first[kEngines[i]] : nlohmann::json();
    if (e.is_object() && e.contains("skipped"))
      out += fmt::format("{}: skipped ({})\n", kTitles[i], e["skipped"].get<std::string>());
    else if (e.is_null())
      out += fmt::format("{}: not run\n", kTitles[i]);
  }
  if (r.contains("checks")) {
    for (const auto& [engine, c] : r["checks"].items()) {
      std::string codes;
      if (c.contains("codes_agree"))
        codes = fmt::format("codes {:.3f} %, ", 100 * c["codes_agree"].get<double>());
      out += fmt::format("check {}: {}classes {:.3f} % agree with {}\n", engine, codes,
                         100 * c["classes_agree"].get<double>(), c["against"].get<std::string>());
    }
  }
  for (const auto& run : r["runs"]) {
    out += fmt::format("threads {}: ISA {}, {}{}, arena {:.1f} MiB\n", run["threads"].get<int>(),
                       run["runtime"]["isa"].get<std::string>(),
                       run["runtime"].value("precision", std::string("fp32")),
                       run["runtime"].value("world_model", true) ? "" : ", no world model",
                       run["runtime"]["arena_bytes"].get<double>() / (1024.0 * 1024.0));
  }
  out +=
      fmt::format("peak RSS {:.1f} MiB\n", r["peak_rss_bytes"].get<double>() / (1024.0 * 1024.0));
  return out;
}

}  // namespace occwm::bench
