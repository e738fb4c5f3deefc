#include "timing.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace occwm::bench {

namespace {
double percentile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return 0.0;
  const double pos = q * static_cast<double>(sorted.size() - 1);
  const auto lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, sorted.size() - 1);
  const double frac = pos - static_cast<double>(lo);
  return sorted[lo] + (sorted[hi] - sorted[lo]) * frac;
}
}  // namespace

TimingStats summarize(std::vector<double> samples_ms) {
  TimingStats s;
  s.n = static_cast<int>(samples_ms.size());
  if (samples_ms.empty()) return s;
  std::sort(samples_ms.begin(), samples_ms.end());
  s.p50 = percentile(samples_ms, 0.50);
  s.p90 = percentile(samples_ms, 0.90);
  s.p99 = percentile(samples_ms, 0.99);
  s.min = samples_ms.front();
  s.max = samples_ms.back();
  s.mean = std::accumulate(samples_ms.begin(), samples_ms.end(), 0.0) / s.n;
  return s;
}

TimingStats time_op(const std::function<void()>& op, int warmup, int reps) {
  for (int i = 0; i < warmup; ++i) op();
  std::vector<double> samples;
  samples.reserve(static_cast<size_t>(std::max(reps, 0)));
  for (int i = 0; i < reps; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    op();
    samples.push_back(elapsed_ms(t0));
  }
  return summarize(std::move(samples));
}

nlohmann::json to_json(const TimingStats& s) {
  return {{"p50", s.p50}, {"p90", s.p90},   {"p99", s.p99}, {"min", s.min},
          {"max", s.max}, {"mean", s.mean}, {"n", s.n}};
}

TimingStats timing_from_json(const nlohmann::json& j) {
  TimingStats s;
  s.p50 = j.at("p50").get<double>();
  s.p90 = j.at("p90").get<double>();
  s.p99 = j.at("p99").get<double>();
  s.min = j.value("min", 0.0);
  s.max = j.value("max", 0.0);
  s.mean = j.value("mean", 0.0);
  s.n = j.value("n", 0);
  return s;
}

}  // namespace occwm::bench
