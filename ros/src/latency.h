// Per-frame latency statistics of the node (receipt of a frame to the publication of its
// forecast): the last kWindow samples, percentiles on request.
#pragma once

#include <cstddef>
#include <vector>

namespace occwm::ros_node {

class LatencyStats {
 public:
  static constexpr std::size_t kWindow = 10000;
  LatencyStats() { samples_.reserve(kWindow); }
  void add(double ms);
  [[nodiscard]] std::size_t count() const { return total_; }
  // The p-quantile (0..1) of the window in ms; 0 when empty.
  [[nodiscard]] double percentile(double p) const;

 private:
  std::vector<double> samples_;
  std::size_t next_ = 0, total_ = 0;
};

}  // namespace occwm::ros_node
