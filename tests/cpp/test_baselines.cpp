#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "occwm/classes.h"
#include "occwm/eval/baselines.h"
#include "occwm/eval/protocol.h"
#include "occwm/geometry.h"
#include "occwm/geometry_eigen.h"
#include "test_eval_helpers.h"

namespace occwm {
namespace {

using eval::copy_last;
using eval::pose_warp;

std::vector<std::uint8_t> random_labels(const GridSpec& g, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<std::uint8_t> v(g.voxel_count());
  for (auto& x : v) {
    const auto r = rng() % 14;
    x = r == 13 ? kUnknown : static_cast<std::uint8_t>(r % 12);
  }
  return v;
}

std::uint8_t filled(std::uint8_t v) { return v == kUnknown ? kEmpty : v; }

Mat4 translation(double x, double y, double z) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m(0, 3) = x;
  m(1, 3) = y;
  m(2, 3) = z;
  return from_eigen(m);
}

// An arbitrary rigid placement of the previous grid, so the tests exercise G0^-1 G1 fully.
Eigen::Matrix4d some_pose() {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, 0.1, 1.0).normalized()).toRotationMatrix();
  m.topRightCorner<3, 1>() = Eigen::Vector3d(1.5, -0.7, 0.25);
  return m;
}

TEST(Baselines, CopyLastIsIdentityWithUnknownFilledEmpty) {
  GridSpec g;
  g.dims = {5, 4, 3};
  const auto prev = random_labels(g, 1);
  std::vector<std::uint8_t> out(prev.size(), 99);
  copy_last(prev, out);
  for (std::size_t i = 0; i < prev.size(); ++i) EXPECT_EQ(out[i], filled(prev[i]));
  std::vector<std::uint8_t> wrong(prev.size() - 1);
  EXPECT_THROW(copy_last(prev, wrong), std::invalid_argument);
}

TEST(Baselines, PoseWarpWithIdentityTransformsEqualsCopyLast) {
  const Sequence seq = testing::make_room_sequence(1);
  const auto& prev = seq.frames[0].labels;
  std::vector<std::uint8_t> a(prev.size()), b(prev.size());
  copy_last(prev, a);
  pose_warp(seq.grid, prev, identity4(), identity4(), b);
  EXPECT_EQ(a, b);
  // Same placement twice (not the identity) is also a plain copy.
  pose_warp(seq.grid, prev, seq.frames[0].grid_to_world, seq.frames[0].grid_to_world, b);
  EXPECT_EQ(a, b);
  const Mat4 g = from_eigen(some_pose());
  pose_warp(seq.grid, prev, g, g, b);
  EXPECT_EQ(a, b);
}

TEST(Baselines, PoseWarpPureTranslationIsAShift) {
  GridSpec g;
  g.dims = {9, 7, 5};
  const auto prev = random_labels(g, 2);
  const double s = static_cast<double>(g.voxel_size);
  const Eigen::Matrix4d g0 = some_pose();
  for (const std::array<int, 3> n :
       {std::array<int, 3>{3, 0, 0}, {0, -2, 0}, {0, 0, 1}, {-4, 2, -1}, {20, 0, 0}}) {
    // The next grid sits n voxels further along its own axes.
    const Eigen::Matrix4d g1 = g0 * to_eigen(translation(n[0] * s, n[1] * s, n[2] * s));
    std::vector<std::uint8_t> out(prev.size(), 99);
    pose_warp(g, prev, from_eigen(g0), from_eigen(g1), out);
    for (int i = 0; i < g.dims[0]; ++i) {
      for (int j = 0; j < g.dims[1]; ++j) {
        for (int k = 0; k < g.dims[2]; ++k) {
          const int si = i + n[0], sj = j + n[1], sk = k + n[2];
          const bool inside =
              si >= 0 && sj >= 0 && sk >= 0 && si < g.dims[0] && sj < g.dims[1] && sk < g.dims[2];
          const std::uint8_t want = inside ? filled(prev[g.index(si, sj, sk)]) : kEmpty;
          ASSERT_EQ(out[g.index(i, j, k)], want) << "shift " << n[0] << "," << n[1] << "," << n[2]
                                                 << " at " << i << "," << j << "," << k;
        }
      }
    }
  }
}

TEST(Baselines, PoseWarpNinetyDegreeYawIsARotatedArray) {
  GridSpec g;
  g.dims = {8, 8, 4};
  const auto prev = random_labels(g, 3);
  const double s = static_cast<double>(g.voxel_size);
  const int n = g.dims[0];
  // Next grid = previous grid turned by +90 degrees about the vertical axis through its centre.
  Eigen::Matrix4d rz = Eigen::Matrix4d::Identity();
  rz.topLeftCorner<3, 3>() =
      Eigen::AngleAxisd(std::numbers::pi / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Matrix4d c = to_eigen(translation(n * s / 2, n * s / 2, 0.0));
  const Eigen::Matrix4d c_inv = to_eigen(translation(-n * s / 2, -n * s / 2, 0.0));
  const Eigen::Matrix4d g0 = some_pose();
  const Eigen::Matrix4d g1 = g0 * c * rz * c_inv;
  std::vector<std::uint8_t> out(prev.size(), 99);
  pose_warp(g, prev, from_eigen(g0), from_eigen(g1), out);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      for (int k = 0; k < g.dims[2]; ++k) {
        // Target centre (i, j) maps to source (n - 1 - j, i).
        ASSERT_EQ(out[g.index(i, j, k)], filled(prev[g.index(n - 1 - j, i, k)]))
            << i << "," << j << "," << k;
      }
    }
  }
}

TEST(Baselines, PoseWarpNeverOutputsUnknown) {
  const Sequence seq = testing::make_room_sequence(2);
  std::vector<std::uint8_t> out(seq.grid.voxel_count());
  pose_warp(seq.grid, seq.frames[0].labels, seq.frames[0].grid_to_world,
            seq.frames[1].grid_to_world, out);
  for (auto v : out) ASSERT_TRUE(v < kNumClasses);
}

TEST(Baselines, ForecastersMatchTheFunctions) {
  const Sequence seq = testing::make_room_sequence(3);
  const std::size_t n = seq.grid.voxel_count();
  std::vector<std::uint8_t> want(n), got(n);
  for (const char* name : {"copy-last", "pose-warp"}) {
    auto f = eval::baseline_factory(name)();
    EXPECT_EQ(f->name(), name);
    f->reset(seq.grid);
    for (int t = 0; t < 2; ++t) {
      const Frame& fr = seq.frames[static_cast<std::size_t>(t)];
      f->observe({eval::pose_of(fr), fr.labels, fr.in_view, false});
    }
    f->forecast(eval::pose_of(seq.frames[2]), got);
    if (std::string(name) == "copy-last") {
      copy_last(seq.frames[1].labels, want);
    } else {
      pose_warp(seq.grid, seq.frames[1].labels, seq.frames[1].grid_to_world,
                seq.frames[2].grid_to_world, want);
    }
    EXPECT_EQ(got, want) << name;
  }
  EXPECT_THROW(eval::baseline_factory("oracle"), std::invalid_argument);
}

TEST(Baselines, PoseWarpBeatsCopyLastOnAMovingCamera) {
  const Sequence seq = testing::make_room_sequence(17);
  const auto spec = eval::protocol_spec(eval::Task::Next);
  eval::EvalResult copy, warp;
  eval::CopyLastForecaster c;
  eval::PoseWarpForecaster w;
  eval::evaluate_sequence(c, seq, spec, eval::Region::Whole, "room", copy);
  eval::evaluate_sequence(w, seq, spec, eval::Region::Whole, "room", warp);
  EXPECT_GT(score(warp.pooled).iou, score(copy.pooled).iou);
  EXPECT_GT(score(warp.pooled).miou, score(copy.pooled).miou);
}

}  // namespace
}  // namespace occwm
