#pragma once
// The geometric baselines: copy-last and pose-warp (docs/metrics.md).
//
// Fill rule (both): a forecast never contains 255. A target voxel whose source is unknown (255)
// or lies outside the previous grid becomes empty (0), the majority class of known voxels (94% of
// known voxels in the real data). The metrics count a predicted 255 as empty too, so the rule and
// the scoring agree.
//
// The functions write into caller-provided buffers and allocate nothing.
#include <cstdint>
#include <memory>
#include <span>
#include <string_view>
#include <vector>

#include "occwm/classes.h"
#include "occwm/eval/forecaster.h"
#include "occwm/geometry.h"
#include "occwm/grid.h"

namespace occwm::eval {

inline constexpr std::uint8_t kFillLabel = kEmpty;

// out = prev with 255 replaced by the fill label. Throws std::invalid_argument on size mismatch.
void copy_last(std::span<const std::uint8_t> prev, std::span<std::uint8_t> out);

// Resamples prev (a grid placed by prev_grid_to_world) into the grid placed by
// next_grid_to_world (both grids have spec `grid`), nearest voxel: for each target voxel centre
// p1 = G1 ((i + 0.5) s, (j + 0.5) s, (k + 0.5) s), the source is the voxel floor(G0^-1 p1 / s).
// Throws std::invalid_argument when a buffer does not have grid.voxel_count() values.
void pose_warp(const GridSpec& grid, std::span<const std::uint8_t> prev,
               const Mat4& prev_grid_to_world, const Mat4& next_grid_to_world,
               std::span<std::uint8_t> out);

// The state both baselines keep: the last observed frame and where its grid sat.
class LastFrameForecaster : public Forecaster {
 public:
  void reset(const GridSpec& grid) final;
  void observe(const Observation& obs) final;

 protected:
  // Throws std::logic_error (naming the baseline) when nothing has been observed yet.
  void require_observation() const;

  GridSpec grid_;
  std::vector<std::uint8_t> last_;
  Mat4 last_grid_to_world_ = identity4();
  bool have_ = false;
};

class CopyLastForecaster final : public LastFrameForecaster {
 public:
  [[nodiscard]] std::string name() const override { return "copy-last"; }
  void forecast(const Pose& next, std::span<std::uint8_t> out) override;
};

class PoseWarpForecaster final : public LastFrameForecaster {
 public:
  [[nodiscard]] std::string name() const override { return "pose-warp"; }
  void forecast(const Pose& next, std::span<std::uint8_t> out) override;
};

// "copy-last", "pose-warp", "history-vote" (history_vote.h) or "motion" (motion.h); throws
// std::invalid_argument naming the choices otherwise.
ForecasterFactory baseline_factory(std::string_view name);
const std::vector<std::string_view>& baseline_names();

}  // namespace occwm::eval
