// The `occwm bench` report: one JSON document and its markdown rendering.
//
// JSON: {machine, build, model: {path, name, preset, variant, file_bytes, load_ms}, sequence,
//        runs: [{threads, runtime, pytorch, pytorch_streaming, onnxruntime,
//                onnxruntime_streaming, ratio, ratio_to}],
//        the same engine objects, ratio and ratio_to at top level (= runs[0]'s, for scripts),
//        checks, onnx_export, peak_rss_bytes, fairness}
// An engine object holds `<op>_ms` (p50/p90/p99/...) and `<op>_ms_p50` for observe, predict,
// rollout_step and rollout6 (runtime also step), or {"skipped": "reason"} (pytorch: null when
// not run). ratio = runtime p50 / PyTorch (full window) p50 per op, as before; ratio_to maps each
// engine that ran to runtime p50 / that engine's p50 per op. checks: per engine, the fraction of
// codes and classes equal to the PyTorch reference at the check point (predict frame W from
// frames 0..W-1).
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace occwm::bench {

// The engines of a run, in report order.
inline constexpr const char* kEngines[] = {"runtime", "pytorch", "pytorch_streaming", "onnxruntime",
                                           "onnxruntime_streaming"};

// Whether a run's engine object holds timings (not null, not skipped).
bool engine_ran(const nlohmann::json& engine);

// Adds `ratio` (runtime / pytorch; null when pytorch did not run) and `ratio_to` (runtime / each
// engine that ran) to a run object.
void add_ratios(nlohmann::json& run);

std::string to_markdown(const nlohmann::json& report);

}  // namespace occwm::bench
