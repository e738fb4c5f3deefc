// Format 1.2 geometry heads: the history warp and soft prior (kernels against their reference
// twins), and the session that keeps the history (ring order, reset, rejected input, rollouts
// that fuse the observed frames at every pose, thread-count invariance).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <span>
#include <stdexcept>
#include <vector>

#include "engine/geo_exec.h"
#include "kernels/geo.h"
#include "kernels/geo_reference.h"
#include "test_geo_model.h"
#include "test_session_util.h"

namespace occwm::testing {
namespace {

using kernels::Exec;
using kernels::GeoSource;
using kernels::GeoWarp;

std::vector<std::uint8_t> random_labels(int n, unsigned seed) {
  return random_geo_labels(n, seed, 65);
}

GeoWarp warp(double deg, double tx, double ty, double tz) { return yaw_warp(deg, tx, ty, tz); }

// Random projection tables (C = 16 and an odd width, the two code paths of the kernel).
struct Tables {
  int c;
  std::vector<float> code_tab, hist_tab, off_w;
  explicit Tables(int channels) : c(channels) {
    std::uint64_t h = 11;
    for (auto* v : {&code_tab, &hist_tab}) {
      v->resize(static_cast<std::size_t>(14) * c);
      for (auto& x : *v) x = geo_rand(h, 0.5f);
    }
    off_w.resize(static_cast<std::size_t>(3) * c);
    for (auto& x : off_w) x = geo_rand(h, 0.5f);
  }
  kernels::GeoEmbedTables view() const {
    return {c, code_tab.data(), hist_tab.data(), off_w.data(), nullptr};
  }
};

TEST(GeoHistoryKernels, EmbedMatchesReference) {
  const int nx = 14, ny = 12, nz = 9, n = nx * ny * nz, classes = 12;
  const std::vector<std::vector<std::uint8_t>> frames = {random_labels(n, 1), random_labels(n, 2),
                                                         random_labels(n, 3)};
  const std::vector<GeoWarp> warps = {warp(3, 0.4, -0.3, 0.1), warp(-6, 1.7, 0.2, -0.6),
                                      warp(11, -2.5, 1.1, 0.3)};
  std::vector<GeoSource> src;
  for (std::size_t i = 0; i < frames.size(); ++i) src.push_back({frames[i].data(), warps[i]});
  for (int count : {1, 3}) {
    const auto f = kernels::ref::geo_features_history(src.data(), count, nx, ny, nz, 255);
    for (int c : {16, 5}) {
      const Tables t(c);
      for (int threads : {1, 2}) {
        std::vector<std::uint8_t> code(n);
        std::vector<float> h(static_cast<std::size_t>(n) * c), prior(n * classes);
        kernels::geo_embed_history(src.data(), count, nx, ny, nz, 255, t.view(), nullptr, classes,
                                   0.8f, code.data(), prior.data(), h.data(), Exec{threads});
        EXPECT_EQ(code, f.code);
        double worst = 0;
        for (int v = 0; v < n; ++v) {
          // h from the reference features, in double
          for (int o = 0; o < c; ++o) {
            double s = static_cast<double>(t.code_tab[f.code[v] * c + o]);
            for (int k = 0; k < 14; ++k)
              s += static_cast<double>(f.hist[v * 14 + k]) *
                   static_cast<double>(t.hist_tab[k * c + o]);
            for (int a = 0; a < 3; ++a)
              s += static_cast<double>(f.offset[v * 3 + a]) *
                   static_cast<double>(t.off_w[a * c + o]);
            const double want = s > 0 ? s : 0;
            worst = std::max(worst, std::abs(want - static_cast<double>(h[v * c + o])));
          }
          // The prior is the histogram itself, bit for bit (the argmax decides on it).
          for (int k = 0; k < classes; ++k) {
            const float want = k == 0 ? f.hist[v * 14] * 0.8f : f.hist[v * 14 + k];
            ASSERT_EQ(prior[v * classes + k], want) << "voxel " << v << " class " << k;
          }
        }
        EXPECT_LT(worst, 2e-5) << "count " << count << " C " << c << " threads " << threads;
      }
    }
  }
}

TEST(GeoHistoryKernels, TheHistogramIsTheMeanOfTheSources) {
  // Two identity-warped frames: every voxel's histogram is half of each frame's one-hot.
  const int nx = 6, ny = 5, nz = 4, n = nx * ny * nz;
  const auto a = random_labels(n, 7), b = random_labels(n, 8);
  const GeoSource src[2] = {{a.data(), warp(0, 0, 0, 0)}, {b.data(), warp(0, 0, 0, 0)}};
  const auto f = kernels::ref::geo_features_history(src, 2, nx, ny, nz, 255);
  for (int v = 0; v < n; ++v) {
    float want[14] = {};
    want[a[v] == 255 ? 12 : a[v]] += 0.5f;
    want[b[v] == 255 ? 12 : b[v]] += 0.5f;
    for (int k = 0; k < 14; ++k) ASSERT_EQ(f.hist[v * 14 + k], want[k]) << v;
    EXPECT_EQ(f.code[v], a[v] == 255 ? 12 : a[v]);  // the newest source's
  }
}

TEST(GeoHistoryKernels, FinishMatchesReference) {
  const int nx = 10, ny = 9, nz = 7, n = nx * ny * nz, classes = 12;
  const auto a = random_labels(n, 4), b = random_labels(n, 5);
  const GeoSource src[2] = {{a.data(), warp(9, 2.2, -1.4, 0.2)}, {b.data(), warp(-4, 0, 3, 0)}};
  const auto f = kernels::ref::geo_features_history(src, 2, nx, ny, nz, 255);
  std::vector<float> prior(n * classes);
  for (int v = 0; v < n; ++v)
    for (int k = 0; k < classes; ++k)
      prior[v * classes + k] = k == 0 ? f.hist[v * 14] * 0.8f : f.hist[v * 14 + k];
  std::uint64_t h = 3;
  std::vector<float> logits(n * classes);
  for (auto& x : logits) x = geo_rand(h, 2.0f);
  long unknown = 0;
  for (int v = 0; v < n; ++v) {
    bool known = false;
    for (int k = 0; k < classes; ++k) known = known || prior[v * classes + k] > 0;
    unknown += !known;
  }
  EXPECT_GT(unknown, 0);  // the case the head decides is exercised
  for (bool soft : {false, true})
    for (bool unknown_only : {false, true}) {
      auto want = logits;
      const auto want_labels =
          kernels::ref::geo_finish_history(want, classes, f, soft, 0.8f, unknown_only, 3.0f);
      auto got = logits;
      std::vector<std::uint8_t> labels(n);
      kernels::geo_finish_history(n, classes, f.code.data(), prior.data(), soft, unknown_only, 3.0f,
                                  got.data(), labels.data(), Exec{2});
      EXPECT_EQ(got, want) << soft << unknown_only;
      EXPECT_EQ(labels, want_labels) << soft << unknown_only;
    }
}

Forecast predict_after(const std::shared_ptr<const Model>& m, int first, int last, int threads,
                       const FramePose& at) {
  Session s(m, with_world(threads));
  for (int t = first; t <= last; ++t) EXPECT_TRUE(s.observe(stream_labels(t), stream_pose(t)));
  Forecast f(*m, 1);
  EXPECT_TRUE(s.predict(at, f.buffers()));
  return f;
}

TEST(GeoHistorySession, AnUntrainedHeadForecastsTheVoteOfTheLastFrames) {
  // history 3, five frames observed: the ring has wrapped; the forecast is the argmax of the
  // scaled mean histogram of frames 4, 3, 2 (newest first), empty where none is known.
  GeoWeights o = history_head(3);
  o.zero_out = true;
  const auto m = geo_model(o);
  const FramePose at = stream_pose(5);
  const Forecast f = predict_after(m, 0, 4, 1, at);
  std::vector<std::vector<std::uint8_t>> frames;
  std::vector<GeoSource> src;
  for (int t = 4; t >= 2; --t) frames.push_back(stream_labels(t));
  for (int i = 0; i < 3; ++i)
    src.push_back({frames[i].data(), engine::geo_warp(stream_pose(4 - i), at, 0.08f)});
  const auto feat = kernels::ref::geo_features_history(src.data(), 3, 60, 60, 36, 255);
  long mixed = 0;
  for (std::size_t v = 0; v < feat.code.size(); ++v) {
    const float* hist = feat.hist.data() + v * 14;
    int best = 0;
    float top = hist[0] * 0.8f;
    for (int k = 1; k < 12; ++k)
      if (hist[k] > top) top = hist[k], best = k;
    ASSERT_EQ(f.labels[v], best) << "voxel " << v;
    mixed += hist[0] > 0 && hist[0] < 1;
  }
  EXPECT_GT(mixed, 0);
}

TEST(GeoHistorySession, ResultsDoNotDependOnTheThreadCount) {
  const auto m = geo_model(history_head(4));
  for (int k : {1, 3}) {
    Session a(m, with_world()), b(m, with_world(2));
    for (int t = 0; t < 6; ++t) {
      ASSERT_TRUE(a.observe(stream_labels(t), stream_pose(t)));
      ASSERT_TRUE(b.observe(stream_labels(t), stream_pose(t)));
    }
    std::vector<FramePose> poses;
    for (int j = 0; j < k; ++j) poses.push_back(stream_pose(6 + j));
    Forecast fa(*m, k), fb(*m, k);
    ASSERT_TRUE(a.rollout(poses, fa.buffers()));
    ASSERT_TRUE(b.rollout(poses, fb.buffers()));
    EXPECT_TRUE(fa == fb) << k << " steps";
  }
}

TEST(GeoHistorySession, ARolloutFusesTheObservedFramesAtEveryPose) {
  // Without feedback, step j of a rollout is the forecast a predict at poses[j] gives.
  const auto m = geo_model(history_head(4));
  Session s(m, with_world());
  for (int t = 0; t < 5; ++t) ASSERT_TRUE(s.observe(stream_labels(t), stream_pose(t)));
  const std::vector<FramePose> poses = {stream_pose(5), stream_pose(6), stream_pose(8)};
  Forecast all(*m, 3, false);
  ASSERT_TRUE(s.rollout(poses, all.buffers()));
  const std::size_t v = static_cast<std::size_t>(m->voxel_count());
  for (std::size_t j = 0; j < poses.size(); ++j) {
    Forecast one(*m, 1, false);
    ASSERT_TRUE(s.predict(poses[j], one.buffers()));
    EXPECT_TRUE(std::equal(one.labels.begin(), one.labels.end(),
                           all.labels.begin() + static_cast<long>(j * v)))
        << "step " << j;
  }
}

TEST(GeoHistorySession, RolloutIsPredictThenObserveForecast) {
  // The evaluation protocol's chain gives the rollout's forecasts: a fed-back forecast drives
  // the world model but does not enter the history of observed frames.
  const auto m = geo_model(history_head(4));
  Session a(m, with_world()), b(m, with_world());
  for (int t = 0; t < 5; ++t) {
    ASSERT_TRUE(a.observe(stream_labels(t), stream_pose(t)));
    ASSERT_TRUE(b.observe(stream_labels(t), stream_pose(t)));
  }
  const std::vector<FramePose> poses = {stream_pose(5), stream_pose(6), stream_pose(7)};
  Forecast all(*m, 3, false);
  ASSERT_TRUE(a.rollout(poses, all.buffers()));
  const std::size_t v = static_cast<std::size_t>(m->voxel_count());
  for (std::size_t j = 0; j < poses.size(); ++j) {
    Forecast one(*m, 1, false);
    ASSERT_TRUE(b.predict(poses[j], one.buffers()));
    EXPECT_TRUE(std::equal(one.labels.begin(), one.labels.end(),
                           all.labels.begin() + static_cast<long>(j * v)))
        << "step " << j;
    ASSERT_TRUE(b.observe_forecast(one.tokens, one.labels, poses[j]));
  }
}

TEST(GeoHistorySession, ResetForgetsTheHistory) {
  const auto m = geo_model(history_head(4));
  const FramePose at = stream_pose(8);
  Session s(m, with_world());
  for (int t = 0; t < 6; ++t) ASSERT_TRUE(s.observe(stream_labels(t), stream_pose(t)));
  s.reset();
  ASSERT_TRUE(s.observe(stream_labels(7), stream_pose(7)));
  Forecast f(*m, 1);
  ASSERT_TRUE(s.predict(at, f.buffers()));
  EXPECT_TRUE(f == predict_after(m, 7, 7, 1, at));
}

TEST(GeoHistorySession, ARefusedObservationLeavesTheHistoryAsItWas) {
  const auto m = geo_model(history_head(3));
  const FramePose at = stream_pose(5);
  Session s(m, with_world());
  for (int t = 0; t < 5; ++t) ASSERT_TRUE(s.observe(stream_labels(t), stream_pose(t)));
  auto bad = stream_labels(5);
  bad[17] = 99;
  EXPECT_FALSE(s.observe(bad, stream_pose(5)));
  FramePose nan_pose = stream_pose(5);
  nan_pose.grid_to_world[3] = std::nan("");
  EXPECT_FALSE(s.observe(stream_labels(5), nan_pose));
  Forecast f(*m, 1);
  ASSERT_TRUE(s.predict(at, f.buffers()));
  EXPECT_TRUE(f == predict_after(m, 0, 4, 1, at));
}

// SessionParams::world_model = false: the warp-only head's labels and probabilities are those of
// a session that runs the world model, the arena is smaller, no world step or tokenizer runs in
// observe, and asking for tokens is refused without touching the state.
TEST(GeoHistorySession, WithoutTheWorldModelTheForecastsAreTheSame) {
  const auto m = geo_model(history_head(4));
  SessionParams on, off;
  on.world_model = true;
  off.world_model = false;
  Session a(m, on), b(m, off);
  EXPECT_LT(b.arena_size(), a.arena_size());
  EXPECT_EQ(Session::arena_bytes(*m, off), b.arena_size());
  for (int t = 0; t < 6; ++t) {
    ASSERT_TRUE(a.observe(stream_labels(t), stream_pose(t)));
    ASSERT_TRUE(b.observe(stream_labels(t), stream_pose(t)));
  }
  const std::size_t v = static_cast<std::size_t>(m->voxel_count());
  const std::size_t pv = v * static_cast<std::size_t>(m->num_classes());
  const std::vector<FramePose> poses = {stream_pose(6), stream_pose(7), stream_pose(9)};
  for (std::size_t k : {std::size_t{1}, std::size_t{3}}) {
    std::vector<std::uint8_t> la(k * v), lb(k * v);
    std::vector<float> pa(k * pv), pb(k * pv);
    const std::span<const FramePose> at(poses.data(), k);
    ASSERT_TRUE(a.rollout(at, {la, pa, {}, {}}));
    std::vector<std::int32_t> tokens(k * static_cast<std::size_t>(m->token_count()), -7);
    const Status refused = b.rollout(at, {lb, pb, tokens, {}});
    EXPECT_EQ(refused.code(), StatusCode::kFailedPrecondition) << refused.message();
    EXPECT_EQ(tokens.front(), -7);
    ASSERT_TRUE(b.rollout(at, {lb, pb, {}, {}}));
    EXPECT_EQ(la, lb) << k << " steps";
    EXPECT_EQ(pa, pb) << k << " steps";
  }
  EXPECT_GT(a.world_steps(), 0);
  EXPECT_EQ(b.world_steps(), 0);
  // Without the world model observe does not tokenise; encode still does, on request.
  EXPECT_EQ(a.last_tokens().size(), static_cast<std::size_t>(m->token_count()));
  EXPECT_TRUE(b.last_tokens().empty());
  std::vector<std::int32_t> ta(static_cast<std::size_t>(m->token_count()), -1), tb(ta);
  ASSERT_TRUE(a.encode(stream_labels(5), ta));
  ASSERT_TRUE(b.encode(stream_labels(5), tb));
  EXPECT_EQ(ta, tb);
  EXPECT_TRUE(std::equal(ta.begin(), ta.end(), a.last_tokens().begin()));
}

// SessionParams::world_model unset: the model decides. A warp-only head forecasts without it
// (what `false` gives: same arena, no world step), a head with token input and the paper's
// model with it; the labels are those of the explicit setting.
TEST(GeoHistorySession, TheModelDecidesWhetherTheWorldModelRuns) {
  const auto warp = geo_model(history_head(4));
  GeoWeights tok_head = history_head(4);
  tok_head.token_input = true;
  const auto tok = geo_model(tok_head);
  EXPECT_FALSE(warp->world_model_by_default());
  EXPECT_TRUE(tok->world_model_by_default());
  EXPECT_TRUE(small_model()->world_model_by_default());
  SessionParams off, on;
  off.world_model = false;
  on.world_model = true;
  Session dflt(warp), explicit_off(warp, off), explicit_on(warp, on);
  EXPECT_FALSE(dflt.runs_world_model());
  EXPECT_FALSE(dflt.params().world_model.has_value());
  EXPECT_TRUE(explicit_on.runs_world_model());
  EXPECT_EQ(dflt.arena_size(), explicit_off.arena_size());
  EXPECT_EQ(Session::arena_bytes(*warp, {}), explicit_off.arena_size());
  EXPECT_TRUE(Session(tok).runs_world_model());
  EXPECT_TRUE(Session(small_model()).runs_world_model());
  for (int t = 0; t < 5; ++t) {
    for (Session* s : {&dflt, &explicit_on})
      ASSERT_TRUE(s->observe(stream_labels(t), stream_pose(t)));
  }
  EXPECT_EQ(dflt.world_steps(), 0);
  EXPECT_GT(explicit_on.world_steps(), 0);
  const std::size_t v = static_cast<std::size_t>(warp->voxel_count());
  std::vector<std::uint8_t> a(v), b(v);
  ASSERT_TRUE(dflt.predict(stream_pose(5), {a, {}, {}, {}}));
  ASSERT_TRUE(explicit_on.predict(stream_pose(5), {b, {}, {}, {}}));
  EXPECT_EQ(a, b);
  // Feeding the forecast back: without the world model there are no tokens to pass.
  const std::vector<std::int32_t> tokens(static_cast<std::size_t>(warp->token_count()), 0);
  const Status refused = dflt.observe_forecast(tokens, a, stream_pose(5));
  EXPECT_EQ(refused.code(), StatusCode::kFailedPrecondition) << refused.message();
  EXPECT_EQ(dflt.frames_observed(), 5);
  ASSERT_TRUE(dflt.observe_forecast({}, a, stream_pose(5)));
  EXPECT_EQ(dflt.frames_observed(), 6);
  ASSERT_TRUE(dflt.predict(stream_pose(6), {a, {}, {}, {}}));
}

TEST(GeoHistorySession, WithoutTheWorldModelIsRefusedWhereForecastsNeedIt) {
  SessionParams off;
  off.world_model = false;
  GeoWeights tok = history_head(4);
  tok.token_input = true;
  EXPECT_THROW(Session(geo_model(tok), off), std::invalid_argument);
  EXPECT_THROW(Session(small_model(), off), std::invalid_argument);
  EXPECT_THROW((void)Session::arena_bytes(*small_model(), off), std::invalid_argument);
}

}  // namespace
}  // namespace occwm::testing
