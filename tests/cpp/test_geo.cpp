// The roboocc-geo head: its kernels against their reference twins on every ISA, and the session
// running it (thread-count invariance, rollout = predict + observe_forecast chain, an untrained
// head is exactly pose-warp, unknown sources, bad input refused).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "engine/geo_exec.h"
#include "kernels/geo.h"
#include "kernels/geo_reference.h"
#include "kernels/isa.h"
#include "kernels/ops.h"
#include "test_geo_model.h"
#include "test_session_util.h"

namespace occwm::testing {
namespace {

using kernels::Exec;
using kernels::GeoWarp;
using kernels::Isa;

std::vector<Isa> isas() {
  std::vector<Isa> out;
  for (Isa i : {Isa::kPortable, Isa::kAvx2, Isa::kAvx512})
    if (kernels::isa_supported(i)) out.push_back(i);
  return out;
}

std::vector<std::uint8_t> random_labels(int n, unsigned seed) { return random_geo_labels(n, seed); }

GeoWarp warp(double deg, double tx, double ty, double tz) { return yaw_warp(deg, tx, ty, tz); }

TEST(GeoKernels, EmbedMatchesReferenceOnEveryIsa) {
  const int nx = 20, ny = 18, nz = 12, n = nx * ny * nz;
  const auto labels = random_labels(n, 3);
  const GeoEmbedTestTables t;
  for (const GeoWarp& w : {warp(0, 0, 0, 0), warp(7.5, 1.3, -2.2, 0.4), warp(90, 19.0, 0, -1)}) {
    const auto f = kernels::ref::geo_features(labels.data(), nx, ny, nz, 255, w);
    const auto want = kernels::ref::geo_project(f, t.code_embed.data(), t.e, nullptr, nullptr,
                                                t.w_in.data(), t.b_in.data(), t.c);
    for (Isa isa : isas()) {
      for (int threads : {1, 2}) {
        std::vector<std::uint8_t> code(n);
        std::vector<float> h(static_cast<std::size_t>(n) * t.c);
        kernels::geo_embed(labels.data(), nx, ny, nz, 255, w, t.view(), nullptr, code.data(),
                           h.data(), Exec{threads, isa});
        EXPECT_EQ(code, f.code) << kernels::isa_name(isa);
        double worst = 0;
        for (std::size_t i = 0; i < h.size(); ++i)
          worst =
              std::max(worst, std::abs(static_cast<double>(h[i]) - static_cast<double>(want[i])));
        EXPECT_LT(worst, 2e-5) << kernels::isa_name(isa);
      }
    }
  }
}

TEST(GeoKernels, IdentityWarpCopiesTheFrameAndHistogramIsOneHot) {
  const int nx = 8, ny = 6, nz = 5, n = nx * ny * nz;
  const auto labels = random_labels(n, 5);
  const auto f = kernels::ref::geo_features(labels.data(), nx, ny, nz, 255, warp(0, 0, 0, 0));
  for (int v = 0; v < n; ++v) {
    const int want = labels[v] == 255 ? 12 : labels[v];
    EXPECT_EQ(f.code[v], want);
    EXPECT_FLOAT_EQ(f.hist[v * 14 + want], 1.0f);
    for (int a = 0; a < 3; ++a) EXPECT_FLOAT_EQ(f.offset[v * 3 + a], 0.0f);
  }
  // A shift by one voxel along x: the last slab has no source.
  const auto s = kernels::ref::geo_features(labels.data(), nx, ny, nz, 255, warp(0, 1, 0, 0));
  for (int y = 0; y < ny; ++y)
    for (int z = 0; z < nz; ++z) {
      EXPECT_EQ(s.code[((nx - 1) * ny + y) * nz + z], kernels::kGeoOutsideCode);
      const int src = labels[(1 * ny + y) * nz + z];
      EXPECT_EQ(s.code[(0 * ny + y) * nz + z], src == 255 ? 12 : src);
    }
}

TEST(GeoKernels, DepthwiseMatchesReferenceOnEveryIsa) {
  const int nx = 14, ny = 11, nz = 16, c = 16, n = nx * ny * nz;  // interior z blocks at d = 4
  std::uint64_t h = 11;
  std::vector<float> in(static_cast<std::size_t>(n) * c), w(static_cast<std::size_t>(c) * 27);
  for (auto& x : in) x = geo_rand(h, 1.0f);
  for (auto& x : w) x = geo_rand(h, 0.5f);
  std::vector<float> tap_major(w.size());
  for (int ch = 0; ch < c; ++ch)
    for (int tap = 0; tap < 27; ++tap) tap_major[tap * c + ch] = w[ch * 27 + tap];
  for (int d : {1, 2, 4}) {
    const auto want = kernels::ref::depthwise3d(in, nx, ny, nz, c, w.data(), 3, d);
    for (Isa isa : isas()) {
      std::vector<float> out(in.size());
      kernels::depthwise3d(in.data(), nx, ny, nz, c, tap_major.data(), 3, d, out.data(),
                           Exec{2, isa});
      double worst = 0;
      for (std::size_t i = 0; i < out.size(); ++i)
        worst =
            std::max(worst, std::abs(static_cast<double>(out[i]) - static_cast<double>(want[i])));
      EXPECT_LT(worst, 1e-5) << "dilation " << d << " " << kernels::isa_name(isa);
    }
  }
}

TEST(GeoKernels, FinishAddsThePriorAndMatchesReference) {
  const int n = 500, classes = 12;
  std::uint64_t h = 13;
  std::vector<float> logits(static_cast<std::size_t>(n) * classes);
  for (auto& x : logits) x = geo_rand(h, 1.0f);
  std::vector<std::uint8_t> code(n);
  for (int v = 0; v < n; ++v) code[v] = static_cast<std::uint8_t>(v % 14);
  auto ref_logits = logits;
  const auto want = kernels::ref::geo_finish(ref_logits, classes, code, 3.0f);
  std::vector<std::uint8_t> labels(n);
  std::vector<float> probs(logits.size());
  kernels::geo_finish(n, classes, code.data(), 3.0f, logits.data(), labels.data(),
                      Exec{1, Isa::kPortable});
  kernels::softmax_rows(n, classes, logits.data(), probs.data(), Exec{1, Isa::kPortable});
  EXPECT_EQ(labels, want);
  EXPECT_EQ(logits, ref_logits);
  for (int v = 0; v < n; ++v) {
    float s = 0;
    for (int c = 0; c < classes; ++c) s += probs[v * classes + c];
    EXPECT_NEAR(s, 1.0f, 1e-5f);
  }
}

// --- the session ----------------------------------------------------------------------------

std::vector<FramePose> future(int from, int k) {
  std::vector<FramePose> p;
  for (int i = 0; i < k; ++i) p.push_back(stream_pose(from + i));
  return p;
}

Forecast run(const std::shared_ptr<const Model>& m, int threads, int k) {
  Session s(m, with_world(threads));
  for (int t = 0; t < 3; ++t) EXPECT_TRUE(s.observe(stream_labels(t), stream_pose(t)));
  Forecast f(*m, k);
  EXPECT_TRUE(s.rollout(future(3, k), f.buffers()));
  return f;
}

TEST(GeoSession, ResultsDoNotDependOnTheThreadCount) {
  for (bool tok : {false, true}) {
    GeoWeights o;
    o.token_input = tok;
    const auto m = geo_model(o);
    EXPECT_TRUE(run(m, 1, 3) == run(m, 2, 3)) << "token_input " << tok;
  }
}

TEST(GeoSession, RolloutIsPredictThenObserveForecast) {
  for (bool tok : {false, true}) {
    GeoWeights o;
    o.token_input = tok;
    const auto m = geo_model(o);
    const Forecast all = run(m, 1, 2);
    Session s(m, with_world());
    for (int t = 0; t < 3; ++t) ASSERT_TRUE(s.observe(stream_labels(t), stream_pose(t)));
    Forecast a(*m, 1), b(*m, 1);
    ASSERT_TRUE(s.predict(stream_pose(3), a.buffers()));
    ASSERT_TRUE(s.observe_forecast(a.tokens, a.labels, stream_pose(3)));
    ASSERT_TRUE(s.predict(stream_pose(4), b.buffers()));
    const std::size_t v = static_cast<std::size_t>(m->voxel_count());
    EXPECT_TRUE(std::equal(a.labels.begin(), a.labels.end(), all.labels.begin()));
    EXPECT_TRUE(
        std::equal(b.labels.begin(), b.labels.end(), all.labels.begin() + static_cast<long>(v)));
    EXPECT_TRUE(std::equal(b.probs.begin(), b.probs.end(),
                           all.probs.begin() + static_cast<long>(v * m->num_classes())));
  }
}

TEST(GeoSession, AnUntrainedHeadForecastsPoseWarp) {
  GeoWeights o;
  o.zero_out = true;
  const auto m = geo_model(o);
  Session s(m, with_world());
  const auto last = stream_labels(1);
  ASSERT_TRUE(s.observe(stream_labels(0), stream_pose(0)));
  ASSERT_TRUE(s.observe(last, stream_pose(1)));
  Forecast f(*m, 1);
  ASSERT_TRUE(s.predict(stream_pose(2), f.buffers()));
  const auto w = engine::geo_warp(stream_pose(1), stream_pose(2), m->info().voxel_size);
  const auto feat = kernels::ref::geo_features(last.data(), 60, 60, 36, 255, w);
  long outside = 0;
  for (std::size_t v = 0; v < feat.code.size(); ++v) {
    const int pw = feat.code[v] >= 12 ? 0 : feat.code[v];
    ASSERT_EQ(f.labels[v], pw) << "voxel " << v;
    outside += feat.code[v] == kernels::kGeoOutsideCode;
  }
  EXPECT_GT(outside, 0);  // the trajectory moves: some space has no source
}

TEST(GeoSession, HugeTranslationsWarpFromOutsideTheGrid) {
  // A rigid pose 100 km away (inside the session's 1,000 km bound): every source is outside;
  // the warp's integer conversions stay defined (clamped), the forecast is valid classes.
  GeoWeights o;
  o.zero_out = true;
  const auto m = geo_model(o);
  Session s(m, with_world());
  ASSERT_TRUE(s.observe(stream_labels(0), stream_pose(0)));
  FramePose far = stream_pose(1);
  far.grid_to_world[3] = 1e5;
  far.cam_to_world[3] = 1e5;
  Forecast f(*m, 1);
  ASSERT_TRUE(s.predict(far, f.buffers()));
  for (const std::uint8_t v : f.labels) ASSERT_EQ(v, 0);
  // 1e30 m is refused (BadInput.HugeTranslations: the pose features overflow).
  far.grid_to_world[3] = 1e30;
  far.cam_to_world[3] = 1e30;
  EXPECT_FALSE(s.predict(far, f.buffers()));
}

TEST(GeoSession, BadForecastFeedbackIsRefusedAndChangesNothing) {
  const auto m = geo_model();
  Session s(m, with_world());
  ASSERT_TRUE(s.observe(stream_labels(0), stream_pose(0)));
  Forecast before(*m, 1), after(*m, 1);
  ASSERT_TRUE(s.predict(stream_pose(1), before.buffers()));
  auto bad = before.labels;
  bad[5] = 40;
  const Status st = s.observe_forecast(before.tokens, bad, stream_pose(1));
  EXPECT_FALSE(st);
  EXPECT_NE(std::string(st.message()).find("labels"), std::string::npos) << st.message();
  EXPECT_FALSE(s.observe_forecast(before.tokens, std::span<const std::uint8_t>(bad.data(), 10),
                                  stream_pose(1)));
  EXPECT_EQ(s.frames_observed(), 1);
  ASSERT_TRUE(s.predict(stream_pose(1), after.buffers()));
  EXPECT_TRUE(before == after);
}

}  // namespace
}  // namespace occwm::testing
