// The fused history (kernels/history_fusion.h, SessionParams::history_fusion): a frame leaving
// the history is removed exactly; the counts do not depend on the thread count; on grids that
// lie on the world lattice the fused vote is the frame-by-frame vote bit for bit; sessions keep
// their fused state through reset and snapshot restore, and fall back to the frames where the
// history spans more than the fused grid.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "engine/geo_exec.h"
#include "kernels/aligned.h"
#include "kernels/history_fusion.h"
#include "occwm/session.h"
#include "test_aligned_model.h"
#include "test_session_util.h"

namespace occwm::testing {
namespace {

constexpr float kVoxel = 0.08f;

kernels::AlignedShape shape() {
  kernels::AlignedShape s;
  s.nx = 60;
  s.ny = 60;
  s.nz = 36;
  s.classes = 13;
  s.pool = 2;
  return s;
}

// A grid pose: yaw (radians) and a translation in voxels of kVoxel.
FramePose grid_pose(double yaw, double tx, double ty, double tz) {
  const double c = std::cos(yaw), s = std::sin(yaw), v = static_cast<double>(kVoxel);
  FramePose p;
  p.grid_to_world = {c, -s, 0, tx * v, s, c, 0, ty * v, 0, 0, 1, tz * v, 0, 0, 0, 1};
  return p;
}

// Deterministic labels: boxes of classes on empty space, some unknown voxels.
std::vector<std::uint8_t> frame_labels(int seed) {
  const kernels::AlignedShape s = shape();
  std::vector<std::uint8_t> l(static_cast<std::size_t>(s.nx) * s.ny * s.nz, 0);
  std::uint64_t h = 0x9e3779b97f4a7c15ull * static_cast<std::uint64_t>(seed + 3);
  auto next = [&] {
    h ^= h >> 31;
    h *= 0xbf58476d1ce4e5b9ull;
    h ^= h >> 29;
    return h;
  };
  for (int b = 0; b < 40; ++b) {
    const int x0 = static_cast<int>(next() % 56), y0 = static_cast<int>(next() % 56);
    const int z0 = static_cast<int>(next() % 32), w = 1 + static_cast<int>(next() % 8);
    const int cls = b % 7 == 0 ? 255 : 1 + static_cast<int>(next() % 12);
    for (int x = x0; x < std::min(s.nx, x0 + w); ++x)
      for (int y = y0; y < std::min(s.ny, y0 + w); ++y)
        for (int z = z0; z < std::min(s.nz, z0 + 4); ++z)
          l[(static_cast<std::size_t>(x) * s.ny + y) * s.nz + z] = static_cast<std::uint8_t>(cls);
  }
  return l;
}

void integrate(std::vector<std::uint16_t>& counts, const std::vector<std::uint8_t>& labels,
               const FramePose& pose, bool remove, int threads) {
  const kernels::AlignedShape s = shape();
  const auto box = kernels::fused_box(engine::world_warp(pose, kVoxel, true), s);
  ASSERT_TRUE(box.ok);
  kernels::Exec e;
  e.threads = threads;
  kernels::fused_integrate(counts.data(), labels.data(), s, engine::world_warp(pose, kVoxel, false),
                           box, remove, e);
}

TEST(HistoryFusion, RemovingTheOldestFrameIsExactOnAnyThreadCount) {
  std::vector<FramePose> poses;
  std::vector<std::vector<std::uint8_t>> labels;
  for (int t = 0; t < 20; ++t) {
    poses.push_back(grid_pose(0.05 * t, 0.37 * t + 0.13, -0.21 * t, 0.3));
    labels.push_back(frame_labels(t));
  }
  std::vector<std::uint16_t> streamed(kernels::kFusedEntries, 0), fresh(streamed), two(streamed);
  for (int t = 0; t < 20; ++t) {
    if (t >= 16) integrate(streamed, labels[t - 16], poses[t - 16], true, 1);
    integrate(streamed, labels[t], poses[t], false, 1);
  }
  for (int t = 19; t >= 4; --t) integrate(fresh, labels[t], poses[t], false, 1);
  for (int t = 4; t < 20; ++t) integrate(two, labels[t], poses[t], false, 2);
  EXPECT_TRUE(streamed == fresh) << "a frame's removal left counts behind";
  EXPECT_TRUE(two == fresh) << "the counts depend on the thread count";
  long total = 0;
  for (auto c : fresh) total += c;
  EXPECT_GT(total, 16L * kernels::kFusedWeight * 60 * 60 * 30) << "the frames added nothing";
}

// Grids on the world lattice (no rotation, whole-voxel translations): every trilinear weight is
// 0 or 1, so the fused vote is exactly the frame-by-frame one.
TEST(HistoryFusion, OnTheWorldLatticeTheFusedVoteIsTheFramesVote) {
  const kernels::AlignedShape s = shape();
  const int n = 6;
  std::vector<std::vector<std::uint8_t>> labels;
  std::vector<FramePose> poses;
  for (int t = 0; t < n; ++t) {
    labels.push_back(frame_labels(10 + t));
    poses.push_back(grid_pose(0.0, 2 * t - 3, t, t % 2));
  }
  const FramePose target = grid_pose(0.0, 2 * n - 1, n + 1, 1);
  std::vector<std::uint16_t> counts(kernels::kFusedEntries, 0);
  for (int t = 0; t < n; ++t) integrate(counts, labels[t], poses[t], false, 1);
  std::vector<kernels::GeoSource> src;
  for (int t = n - 1; t >= 0; --t)
    src.push_back({labels[t].data(), engine::geo_warp(poses[t], target, kVoxel)});
  kernels::AlignedPrior rule;
  rule.known = true;
  const std::size_t voxels = static_cast<std::size_t>(s.nx) * s.ny * s.nz;
  const std::size_t feats = static_cast<std::size_t>(s.cells_x()) * s.cells_y() * s.features();
  std::vector<float> f0(feats), f1(feats), p0(voxels * 13), p1(voxels * 13), m0(voxels), m1(voxels);
  kernels::FusedVotes fv;
  fv.counts = counts.data();
  fv.grid_to_world = engine::world_warp(target, kVoxel, true);
  fv.frames = n;
  for (int threads : {1, 2}) {
    kernels::Exec e;
    e.threads = threads;
    kernels::aligned_inputs(src.data(), n, s, rule, f0.data(), p0.data(), m0.data(), e);
    kernels::aligned_inputs(src.data(), n, s, rule, f1.data(), p1.data(), m1.data(), e, &fv);
    EXPECT_TRUE(f0 == f1) << threads << " thread(s): features";
    EXPECT_TRUE(p0 == p1) << threads << " thread(s): prior";
    EXPECT_TRUE(m0 == m1) << threads << " thread(s): class mass";
  }
  // Off the lattice the two differ (the second resampling), but not by much.
  const FramePose off = grid_pose(0.1, 2 * n - 0.6, n + 1.3, 1.2);
  src.clear();
  for (int t = n - 1; t >= 0; --t)
    src.push_back({labels[t].data(), engine::geo_warp(poses[t], off, kVoxel)});
  fv.grid_to_world = engine::world_warp(off, kVoxel, true);
  kernels::Exec e;
  kernels::aligned_inputs(src.data(), n, s, rule, f0.data(), p0.data(), m0.data(), e);
  kernels::aligned_inputs(src.data(), n, s, rule, f1.data(), p1.data(), m1.data(), e, &fv);
  double diff = 0.0;
  for (std::size_t v = 0; v < voxels; ++v) diff += static_cast<double>(std::fabs(m0[v] - m1[v]));
  EXPECT_GT(diff, 0.0);
  EXPECT_LT(diff / static_cast<double>(voxels), 0.05) << "mean class-mass difference";
}

TEST(HistoryFusion, BoxesFitTheTorusOrNot) {
  const kernels::AlignedShape s = shape();
  const auto a = kernels::fused_box(engine::world_warp(grid_pose(0, 0, 0, 0), kVoxel, true), s);
  const auto b = kernels::fused_box(engine::world_warp(grid_pose(0.7, 30, 20, 0), kVoxel, true), s);
  const auto far = kernels::fused_box(engine::world_warp(grid_pose(0, 90, 0, 0), kVoxel, true), s);
  const kernels::FusedBox ab[2] = {a, b}, afar[2] = {a, far};
  EXPECT_TRUE(kernels::fused_fits(ab, 2));
  EXPECT_FALSE(kernels::fused_fits(afar, 2));
  const auto huge =
      kernels::fused_box(engine::world_warp(grid_pose(0, 1e13, 0, 0), kVoxel, true), s);
  EXPECT_FALSE(huge.ok);
}

struct Forecast {
  std::vector<std::uint8_t> labels;
  std::vector<float> probs;
  bool operator==(const Forecast& o) const { return labels == o.labels && probs == o.probs; }
};

Forecast forecast(Session& s, const Model& m, const FramePose& at) {
  Forecast f{std::vector<std::uint8_t>(m.voxel_count()),
             std::vector<float>(static_cast<std::size_t>(m.voxel_count()) * m.num_classes())};
  EXPECT_TRUE(s.predict(at, {f.labels, f.probs, {}, {}}));
  return f;
}

TEST(HistoryFusion, SessionsKeepTheFusedStateThroughResetAndRestore) {
  const auto m = aligned_model();
  SessionParams fused;
  fused.history_fusion = HistoryFusion::kFused;
  Session a(m, fused), b(m, fused);
  for (int t = 0; t < 20; ++t) ASSERT_TRUE(a.observe(stream_labels(t), stream_pose(t)));
  const Forecast fa = forecast(a, *m, stream_pose(20));
  // The same frames after a reset, and a restore of a's state into a third session.
  for (int t = 0; t < 3; ++t) ASSERT_TRUE(b.observe(stream_labels(40 + t), stream_pose(t)));
  b.reset();
  for (int t = 0; t < 20; ++t) ASSERT_TRUE(b.observe(stream_labels(t), stream_pose(t)));
  EXPECT_TRUE(forecast(b, *m, stream_pose(20)) == fa);
  const std::vector<std::uint8_t> snap = a.save_snapshot();
  Session c(m, fused);
  ASSERT_TRUE(c.observe(stream_labels(7), stream_pose(2)));
  c.restore_snapshot(snap);
  EXPECT_TRUE(forecast(c, *m, stream_pose(20)) == fa);
  // Against the frame-by-frame vote: another forecast, close to it.
  Session frames(m, SessionParams{});
  for (int t = 0; t < 20; ++t) ASSERT_TRUE(frames.observe(stream_labels(t), stream_pose(t)));
  const Forecast ff = forecast(frames, *m, stream_pose(20));
  int same = 0;
  for (std::size_t i = 0; i < ff.labels.size(); ++i) same += ff.labels[i] == fa.labels[i];
  EXPECT_LT(same, static_cast<int>(ff.labels.size()));
  EXPECT_GT(same, static_cast<int>(ff.labels.size() * 9 / 10));
}

TEST(HistoryFusion, AHistoryWiderThanTheGridTakesTheFrames) {
  const auto m = aligned_model();
  SessionParams fused;
  fused.history_fusion = HistoryFusion::kFused;
  fused.pose_jump = PoseJumpPolicy::kIgnore;
  Session a(m, fused), b(m, SessionParams{});
  // 0.4 m a frame: 16 frames span 6 m, more than the 10.24 m grid holds with the frames' width
  // once the forecast is 3 m further.
  auto pose = [](int t) { return grid_pose(0.0, 5.0 * t, 0.0, 0.0); };
  for (int t = 0; t < 16; ++t) {
    ASSERT_TRUE(a.observe(stream_labels(t), pose(t)));
    ASSERT_TRUE(b.observe(stream_labels(t), pose(t)));
  }
  EXPECT_TRUE(forecast(a, *m, pose(30)) == forecast(b, *m, pose(30)));
}

TEST(HistoryFusion, OnlyAnAlignedModelFuses) {
  SessionParams fused;
  fused.history_fusion = HistoryFusion::kFused;
  EXPECT_THROW(Session(geo_model(), fused), std::invalid_argument);
  SessionParams bad;
  bad.history_fusion = static_cast<HistoryFusion>(7);
  EXPECT_THROW(Session(aligned_model(), bad), std::invalid_argument);
}

}  // namespace
}  // namespace occwm::testing
