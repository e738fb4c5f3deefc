#include "latency.h"

#include <algorithm>
#include <cmath>

namespace occwm::ros_node {

void LatencyStats::add(double ms) {
  if (samples_.size() < kWindow) {
    samples_.push_back(ms);
  } else {
    samples_[next_] = ms;
    next_ = (next_ + 1) % kWindow;
  }
  ++total_;
}

double LatencyStats::percentile(double p) const {
  if (samples_.empty()) return 0.0;
  std::vector<double> v = samples_;
  const auto at = static_cast<std::size_t>(std::clamp(
      std::ceil(p * static_cast<double>(v.size())) - 1.0, 0.0, static_cast<double>(v.size() - 1)));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(at), v.end());
  return v[at];
}

}  // namespace occwm::ros_node
