#pragma once
// The people-motion baseline ("motion"): a non-learned guess of where people go, so that a
// learned model's gain on people is measured against a real one (docs/metrics.md "motion").
//
// The history vote's forecast, and on top of it each person of the last observed frame (a
// 26-connected component of person voxels) moved on by its displacement since the frame before:
// the component whose centroid is nearest in that frame (within 1 m, both frames placed in the
// world through their grid poses) gives the displacement (horizontal), none found gives zero.
// The moved voxels are written into the next grid as person. (Clearing the vote's own person
// voxels first, so that no ghost stays behind, scored lower on mini-view-people's person class:
// a frame sees only the near surface of a person, which the vote over frames fills out.)
// Without person voxels it forecasts exactly what history-vote does.
#include <cstdint>
#include <span>
#include <vector>

#include "occwm/eval/forecaster.h"
#include "occwm/eval/history_vote.h"

namespace occwm::eval {

class MotionForecaster final : public Forecaster {
 public:
  [[nodiscard]] std::string name() const override { return "motion"; }
  void use_classes(const std::vector<ClassInfo>& classes) override;
  void reset(const GridSpec& grid) override;
  void observe(const Observation& obs) override;
  void forecast(const Pose& next, std::span<std::uint8_t> out) override;

 private:
  struct Frame {
    std::vector<std::uint8_t> labels;
    Mat4 grid_to_world = identity4();
  };
  HistoryVoteForecaster vote_;
  GridSpec grid_;
  Frame last_, before_;
  int seen_ = 0;  // observed frames since reset (up to 2 matter)
};

}  // namespace occwm::eval
