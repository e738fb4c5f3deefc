// Repetition timing for the benchmark harness: warm-up, repetitions, order statistics.
#pragma once

#include <chrono>
#include <functional>
#include <vector>

#include <nlohmann/json.hpp>

namespace occwm::bench {

// Order statistics of one operation's repetitions, in milliseconds.
struct TimingStats {
  double p50 = 0, p90 = 0, p99 = 0, min = 0, max = 0, mean = 0;
  int n = 0;
};

// Linear-interpolated percentiles (numpy's default), so the runtime's figures and the PyTorch
// script's are computed the same way.
TimingStats summarize(std::vector<double> samples_ms);

// Runs `op` `warmup` times untimed, then `reps` times timed with a steady clock.
TimingStats time_op(const std::function<void()>& op, int warmup, int reps);

nlohmann::json to_json(const TimingStats& s);
TimingStats timing_from_json(const nlohmann::json& j);

inline double elapsed_ms(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - since)
      .count();
}

}  // namespace occwm::bench
