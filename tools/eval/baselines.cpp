#include "occwm/eval/baselines.h"
#include "occwm/eval/history_vote.h"
#include "occwm/eval/motion.h"
#include "occwm/geometry_eigen.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/Core>

namespace occwm::eval {
namespace {

void check_size(std::size_t got, std::size_t want, const char* what) {
  if (got != want) {
    throw std::invalid_argument(std::string(what) + " has " + std::to_string(got) +
                                " voxels, expected " + std::to_string(want));
  }
}

}  // namespace

Pose pose_of(const Frame& f) { return {f.index, f.cam_to_world, f.grid_to_world, f.intrinsics}; }

Pose observed_pose_of(const Frame& f) {
  return {f.index, observed_cam_to_world(f), observed_grid_to_world(f), f.intrinsics};
}

void copy_last(std::span<const std::uint8_t> prev, std::span<std::uint8_t> out) {
  check_size(out.size(), prev.size(), "copy-last: output");
  for (std::size_t i = 0; i < prev.size(); ++i) {
    out[i] = prev[i] == kUnknown ? kFillLabel : prev[i];
  }
}

void pose_warp(const GridSpec& grid, std::span<const std::uint8_t> prev,
               const Mat4& prev_grid_to_world, const Mat4& next_grid_to_world,
               std::span<std::uint8_t> out) {
  const std::size_t n = grid.voxel_count();
  check_size(prev.size(), n, "pose-warp: previous frame");
  check_size(out.size(), n, "pose-warp: output");
  // Target grid -> source grid, in voxel units: q = R c + t / s for the voxel centre c (in voxels).
  const Eigen::Matrix4d m =
      rigid_inverse(to_eigen(prev_grid_to_world)) * to_eigen(next_grid_to_world);
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = m.topRightCorner<3, 1>() / static_cast<double>(grid.voxel_size);
  const int nx = grid.dims[0], ny = grid.dims[1], nz = grid.dims[2];
  for (int i = 0; i < nx; ++i) {
    for (int j = 0; j < ny; ++j) {
      const Eigen::Vector3d row = r.col(0) * (i + 0.5) + r.col(1) * (j + 0.5) + t;
      std::size_t o = grid.index(i, j, 0);
      for (int k = 0; k < nz; ++k, ++o) {
        const Eigen::Vector3d q = row + r.col(2) * (k + 0.5);
        const double fx = std::floor(q.x()), fy = std::floor(q.y()), fz = std::floor(q.z());
        std::uint8_t v = kFillLabel;
        if (fx >= 0.0 && fy >= 0.0 && fz >= 0.0 && fx < nx && fy < ny && fz < nz) {
          v = prev[grid.index(static_cast<int>(fx), static_cast<int>(fy), static_cast<int>(fz))];
          if (v == kUnknown) v = kFillLabel;
        }
        out[o] = v;
      }
    }
  }
}

void LastFrameForecaster::reset(const GridSpec& grid) {
  grid_ = grid;
  last_.assign(grid.voxel_count(), kFillLabel);
  have_ = false;
}

void LastFrameForecaster::observe(const Observation& obs) {
  check_size(obs.labels.size(), grid_.voxel_count(), (name() + ": observation").c_str());
  last_.assign(obs.labels.begin(), obs.labels.end());
  last_grid_to_world_ = obs.pose.grid_to_world;
  have_ = true;
}

void LastFrameForecaster::require_observation() const {
  if (!have_) throw std::logic_error(name() + ": forecast before any observation");
}

void CopyLastForecaster::forecast(const Pose& /*next*/, std::span<std::uint8_t> out) {
  require_observation();
  copy_last(last_, out);
}

void PoseWarpForecaster::forecast(const Pose& next, std::span<std::uint8_t> out) {
  require_observation();
  pose_warp(grid_, last_, last_grid_to_world_, next.grid_to_world, out);
}

const std::vector<std::string_view>& baseline_names() {
  static const std::vector<std::string_view> names{"copy-last", "pose-warp", "history-vote",
                                                   "motion"};
  return names;
}

ForecasterFactory baseline_factory(std::string_view name) {
  if (name == "copy-last") return [] { return std::make_unique<CopyLastForecaster>(); };
  if (name == "pose-warp") return [] { return std::make_unique<PoseWarpForecaster>(); };
  if (name == "history-vote") return [] { return std::make_unique<HistoryVoteForecaster>(); };
  if (name == "motion") return [] { return std::make_unique<MotionForecaster>(); };
  throw std::invalid_argument("unknown baseline \"" + std::string(name) +
                              "\" (choices: copy-last, pose-warp, history-vote, motion)");
}

}  // namespace occwm::eval
