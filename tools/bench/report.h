// The `occwm bench` report: one JSON document and its markdown rendering.
//
// JSON: {machine, build, model: {path, name, preset, variant, file_bytes, load_ms},
//        runs: [{threads, runtime: {...}, pytorch: {...} | null, ratio: {...} | null}],
//        runtime, pytorch, ratio (= runs[0]'s, for scripts), peak_rss_bytes, fairness}
// runtime/pytorch hold `<op>_ms` (p50/p90/p99/...) and `<op>_ms_p50` for observe, predict,
// rollout_step and rollout6 (runtime also step); ratio = runtime p50 / PyTorch p50 per op.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace occwm::bench {

// Adds `ratio` to a run object holding `runtime` and `pytorch` (null when pytorch is null).
void add_ratios(nlohmann::json& run);

std::string to_markdown(const nlohmann::json& report);

}  // namespace occwm::bench
