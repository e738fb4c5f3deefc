#pragma once
// The history-vote baseline: the rule behind the former default model roboocc-geo-small, as a
// documented, non-learned forecaster (docs/metrics.md "history-vote").
//
// The last `history` observed frames (observations only: a rollout's own forecasts are not fed
// back) are warped into the next grid through their grid poses. Per target voxel centre, each
// source contributes its trilinear class histogram at the warped point (the 8 surrounding
// source voxels weighted trilinearly; unknown voxels and voxels outside the source grid vote
// for no class). The histograms are averaged over the sources; the forecast is the class with
// the largest mean weight, the empty class's weight scaled by `empty_scale` (0.8: a thin
// surface seen from unsnapped lattices keeps its voxel), the lowest class on ties; a voxel no
// source knows is forecast empty. The arithmetic follows the runtime's history warp
// (kernels/geo_history.cpp) operation for operation, so the labels equal the model's.
#include <cstdint>
#include <deque>
#include <span>
#include <vector>

#include "occwm/classes.h"
#include "occwm/eval/forecaster.h"

namespace occwm::eval {

struct HistoryVoteOptions {
  int history = 16;
  float empty_scale = 0.8f;
};

class HistoryVoteForecaster final : public Forecaster {
 public:
  explicit HistoryVoteForecaster(HistoryVoteOptions opts = {});
  [[nodiscard]] std::string name() const override { return "history-vote"; }
  void use_classes(const std::vector<ClassInfo>& classes) override;
  void reset(const GridSpec& grid) override;
  void observe(const Observation& obs) override;
  void forecast(const Pose& next, std::span<std::uint8_t> out) override;

 private:
  struct Source {
    std::vector<std::uint8_t> labels;
    Mat4 grid_to_world = identity4();
  };
  HistoryVoteOptions opts_;
  GridSpec grid_;
  int classes_ = kNumClasses;
  std::deque<Source> sources_;  // newest first
};

}  // namespace occwm::eval
