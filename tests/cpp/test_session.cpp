// Session behaviour: streaming == full recompute, speculative rollouts, the predict/observe
// reuse, determinism across threads and sessions, reset, arenas.
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <thread>

#include "engine/pose.h"
#include "engine/session_state.h"
#include "occwm/model_graph.h"
#include "test_full_recompute.h"
#include "test_session_util.h"

namespace occwm::testing {
namespace {

const std::shared_ptr<const Model>& model() {
  static const auto m = small_model();
  return m;
}

// Streams T frames of tokens through a session and returns the logits of every world step
// (frames 0..T-2 from observe, frame T-1 from a final predict).
std::vector<std::vector<float>> stream(const std::shared_ptr<const Model>& m, int frames,
                                       const SessionParams& params) {
  Session s(m, params);
  LogitsRecorder rec;
  s.set_trace(&rec);
  for (int t = 0; t < frames; ++t) EXPECT_TRUE(s.observe_tokens(stream_tokens(t), stream_pose(t)));
  Forecast f(*m, 1, false);
  EXPECT_TRUE(s.predict(stream_pose(frames), f.buffers()));
  std::vector<std::vector<float>> out;
  for (int t = 0; t < frames; ++t) out.push_back(rec.logits.at(t));
  return out;
}

std::vector<std::vector<float>> recompute(const std::shared_ptr<const Model>& m, int frames,
                                          KernelIsa isa) {
  std::vector<std::vector<std::int32_t>> tokens;
  std::vector<std::array<float, 18>> conds;
  for (int t = 0; t < frames; ++t) {
    tokens.push_back(stream_tokens(t));
    std::array<float, 18> c;
    engine::encode_pose(stream_pose(t), stream_pose(t + 1), c.data());
    conds.push_back(c);
  }
  return full_recompute(*m, tokens, conds, isa);
}

double max_rel(const std::vector<float>& a, const std::vector<float>& b) {
  double err = 0.0, scale = 1e-30;
  for (size_t i = 0; i < a.size(); ++i) {
    err = std::max(err, std::abs(static_cast<double>(a[i]) - static_cast<double>(b[i])));
    scale = std::max(scale, std::abs(static_cast<double>(b[i])));
  }
  return err / scale;
}

void expect_streaming_equals_full(const std::shared_ptr<const Model>& m, int frames,
                                  bool also_portable) {
  const auto full = recompute(m, frames, KernelIsa::kAuto);
  // Same kernels, same order: bit-identical, for any thread count.
  const auto exact = stream(m, frames, {2, 0, KernelIsa::kAuto});
  for (int t = 0; t < frames; ++t) EXPECT_EQ(exact[t], full[t]) << "frame " << t;
  if (!also_portable) return;
  // Another ISA: within float rounding.
  const auto portable = stream(m, frames, {1, 0, KernelIsa::kPortable});
  for (int t = 0; t < frames; ++t) EXPECT_LT(max_rel(portable[t], full[t]), 1e-5) << "frame " << t;
}

TEST(Streaming, EqualsFullRecomputePastTheAttentionWindow) {
  expect_streaming_equals_full(model(), 20, true);  // W = 16: 4 frames of K/V eviction
}

TEST(Streaming, EqualsFullRecomputeWithAShortWindow) {
  expect_streaming_equals_full(small_model("roboocc", 3), 11, false);  // W = 3: eviction from 3
}

TEST(Streaming, PoseFreeVariantEqualsFullRecompute) {
  expect_streaming_equals_full(small_model("hsta-only", 4), 7, false);
}

TEST(Streaming, ReceptiveFieldBoundsTheHistory) {
  const auto m = small_model("roboocc", 3);
  const int r = m->receptive_field();
  EXPECT_EQ(r, 4 * (12 + 2));  // 4 layers x (HSTA long branch 6 + 6, attention W - 1 = 2)
  EXPECT_EQ(model()->receptive_field(), 4 * (12 + 15));
  const int frames = r + 6;
  const auto streamed = stream(m, frames, {1, 0, KernelIsa::kAuto});
  // A full recompute over only the last r + 1 frames gives the same last forecast, bit for bit
  // (same kernels);
  // one frame fewer does not.
  for (const int keep : {r + 1, r}) {
    std::vector<std::vector<std::int32_t>> tokens;
    std::vector<std::array<float, 18>> conds;
    for (int t = frames - keep; t < frames; ++t) {
      tokens.push_back(stream_tokens(t));
      std::array<float, 18> c;
      engine::encode_pose(stream_pose(t), stream_pose(t + 1), c.data());
      conds.push_back(c);
    }
    const auto full = full_recompute(*m, tokens, conds, KernelIsa::kAuto);
    if (keep == r + 1)
      EXPECT_EQ(full.back(), streamed.back());
    else
      EXPECT_NE(full.back(), streamed.back());
  }
}

// Runs `frames` observations, then a predict, returns the forecast.
Forecast observe_then_predict(Session& s, int from, int to) {
  for (int t = from; t < to; ++t) EXPECT_TRUE(s.observe(stream_labels(t), stream_pose(t)));
  Forecast f(s.model(), 1);
  EXPECT_TRUE(s.predict(stream_pose(to), f.buffers()));
  return f;
}

TEST(Session, RolloutIsSpeculative) {
  Session plain(model());
  Session spec(model());
  const Forecast a0 = observe_then_predict(plain, 0, 5);
  const Forecast b0 = observe_then_predict(spec, 0, 5);
  EXPECT_EQ(a0, b0);
  // A long rollout (past every ring length) in the middle of the stream ...
  std::vector<FramePose> future;
  for (int j = 0; j < 20; ++j) future.push_back(stream_pose(40 + 3 * j));
  Forecast r(*model(), 20, false);
  ASSERT_TRUE(spec.rollout(future, r.buffers()));
  EXPECT_EQ(spec.frames_observed(), 5);
  EXPECT_EQ(spec.world_steps(), 4);
  // ... changes nothing the stream sees afterwards.
  EXPECT_EQ(observe_then_predict(plain, 5, 9), observe_then_predict(spec, 5, 9));
}

TEST(Session, RolloutFirstStepIsThePredictAndStepsFeedArgmaxBack) {
  Session s(model());
  observe_then_predict(s, 0, 3);
  Forecast one(*model(), 1);
  ASSERT_TRUE(s.predict(stream_pose(3), one.buffers()));
  const std::vector<FramePose> future = {stream_pose(3), stream_pose(4), stream_pose(5)};
  Forecast three(*model(), 3);
  ASSERT_TRUE(s.rollout(future, three.buffers()));
  const size_t v = 60 * 60 * 36, c = 900;
  EXPECT_TRUE(std::equal(one.labels.begin(), one.labels.end(), three.labels.begin()));
  EXPECT_TRUE(std::equal(one.tokens.begin(), one.tokens.end(), three.tokens.begin()));
  // step 2 equals observing the step-1 forecast tokens and predicting again
  Session t(model());
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(t.observe(stream_labels(i), stream_pose(i)));
  ASSERT_TRUE(t.observe_tokens(std::span(three.tokens).subspan(0, c), stream_pose(3)));
  Forecast two(*model(), 1);
  ASSERT_TRUE(t.predict(stream_pose(4), two.buffers()));
  EXPECT_TRUE(std::equal(two.tokens.begin(), two.tokens.end(), three.tokens.begin() + c));
  EXPECT_TRUE(std::equal(two.labels.begin(), two.labels.end(), three.labels.begin() + v));
  // class probabilities agree with the labels
  for (size_t i = 0; i < v; i += 997) {
    const float* p = three.probs.data() + i * 12;
    EXPECT_EQ(std::max_element(p, p + 12) - p, three.labels[i]);
  }
}

TEST(Session, PredictThenObserveReusesOrRecomputesTheStep) {
  for (bool same_pose : {true, false}) {
    Session a(model()), b(model());
    for (int t = 0; t < 4; ++t) {
      ASSERT_TRUE(a.observe(stream_labels(t), stream_pose(t)));
      ASSERT_TRUE(b.observe(stream_labels(t), stream_pose(t)));
      Forecast f(*model(), 1, false);  // b predicts before each next observe
      ASSERT_TRUE(b.predict(same_pose ? stream_pose(t + 1) : stream_pose(t + 7), f.buffers()));
    }
    EXPECT_EQ(observe_then_predict(a, 4, 6), observe_then_predict(b, 4, 6)) << same_pose;
  }
}

TEST(Session, ForecastsDoNotDependOnTheThreadCount) {
  Session one(model(), {1});
  Session two(model(), {2});
  for (int t = 0; t < 3; ++t) {
    ASSERT_TRUE(one.observe(stream_labels(t), stream_pose(t)));
    ASSERT_TRUE(two.observe(stream_labels(t), stream_pose(t)));
    EXPECT_TRUE(
        std::equal(one.last_tokens().begin(), one.last_tokens().end(), two.last_tokens().begin()));
  }
  const std::vector<FramePose> future = {stream_pose(3), stream_pose(4)};
  Forecast f1(*model(), 2), f2(*model(), 2);
  ASSERT_TRUE(one.rollout(future, f1.buffers()));
  ASSERT_TRUE(two.rollout(future, f2.buffers()));
  EXPECT_EQ(f1, f2);
}

TEST(Session, SessionsInParallelThreadsMatchSerialRuns) {
  constexpr int kSessions = 3;
  auto run = [](int id) {
    Session s(model(), {1 + id % 2});
    return observe_then_predict(s, id, id + 4);
  };
  std::vector<Forecast> serial;
  for (int i = 0; i < kSessions; ++i) serial.push_back(run(i));
  std::vector<Forecast> parallel(kSessions, Forecast(*model(), 1));
  std::vector<std::thread> threads;
  for (int i = 0; i < kSessions; ++i) threads.emplace_back([&, i] { parallel[i] = run(i); });
  for (auto& t : threads) t.join();
  for (int i = 0; i < kSessions; ++i) EXPECT_EQ(serial[i], parallel[i]) << "session " << i;
}

TEST(Session, ResetStartsAFreshStream) {
  Session a(model()), b(model());
  observe_then_predict(a, 10, 14);
  a.reset();
  EXPECT_EQ(a.frames_observed(), 0);
  EXPECT_TRUE(a.last_tokens().empty());
  EXPECT_EQ(observe_then_predict(a, 0, 3), observe_then_predict(b, 0, 3));
}

TEST(Session, BoundedRolloutMatchesUnboundedAndRefusesLonger) {
  Session bounded(model(), {1, 3}), free(model(), {1, 0});
  EXPECT_LT(Session::arena_bytes(*model(), {1, 3}), Session::arena_bytes(*model(), {1, 0}));
  EXPECT_LT(Session::arena_bytes(*model(), {1, 1}), Session::arena_bytes(*model(), {1, 3}));
  observe_then_predict(bounded, 0, 4);
  observe_then_predict(free, 0, 4);
  const std::vector<FramePose> future = {stream_pose(4), stream_pose(5), stream_pose(6)};
  Forecast a(*model(), 3), b(*model(), 3);
  ASSERT_TRUE(bounded.rollout(future, a.buffers()));
  ASSERT_TRUE(free.rollout(future, b.buffers()));
  EXPECT_EQ(a, b);
  const std::vector<FramePose> longer = {stream_pose(4), stream_pose(5), stream_pose(6),
                                         stream_pose(7)};
  Forecast c(*model(), 4);
  EXPECT_EQ(bounded.rollout(longer, c.buffers()).code(), StatusCode::kOutOfRange);
}

TEST(Session, CallerProvidedArena) {
  const SessionParams params{1, 2};
  const size_t bytes = Session::arena_bytes(*model(), params);
  std::vector<std::byte> storage(bytes + 64);
  auto* base = reinterpret_cast<std::byte*>(
      (reinterpret_cast<std::uintptr_t>(storage.data()) + 63) / 64 * 64);
  EXPECT_THROW((void)Session(model(), params, std::span(base, bytes - 64)), std::invalid_argument);
  EXPECT_THROW((void)Session(model(), params, std::span(base + 4, bytes)), std::invalid_argument);
  Session in_place(model(), params, std::span(base, bytes));
  Session own(model(), params);
  EXPECT_EQ(in_place.arena_size(), bytes);
  EXPECT_EQ(observe_then_predict(in_place, 0, 3), observe_then_predict(own, 0, 3));
}

TEST(Session, IsaChoiceAndPortablePathAgree) {
  Session portable(model(), {1, 0, KernelIsa::kPortable});
  Session fast(model(), {1, 0, KernelIsa::kAuto});
  EXPECT_EQ(portable.isa(), KernelIsa::kPortable);
  EXPECT_NE(fast.isa(), KernelIsa::kAuto);
  const Forecast a = observe_then_predict(portable, 0, 4);
  const Forecast b = observe_then_predict(fast, 0, 4);
  long same = 0;
  for (size_t i = 0; i < a.tokens.size(); ++i) same += a.tokens[i] == b.tokens[i];
  EXPECT_GE(static_cast<double>(same) / static_cast<double>(a.tokens.size()), 0.999);
  EXPECT_LT(max_rel(a.logits, b.logits), 1e-4);
}

// bf16 sessions: close to fp32 but not equal (bf16 did run), the portable bf16 kernel close to
// the AVX512_BF16 one, OCCWM_PRECISION honoured by kAuto. Logits are not compared element by
// element: an observed cell whose code flips (the tokenizer runs in bf16 too) changes that cell's
// whole forecast; the share of equal forecast codes is what a user sees.
double token_agreement(const Forecast& a, const Forecast& b) {
  long same = 0;
  for (size_t i = 0; i < a.tokens.size(); ++i) same += a.tokens[i] == b.tokens[i];
  return static_cast<double>(same) / static_cast<double>(a.tokens.size());
}

TEST(Session, Bf16ForecastsStayCloseToFp32) {
  Session fp32(model(), {1, 0, KernelIsa::kAuto, Precision::kFp32});
  Session bf16(model(), {1, 0, KernelIsa::kAuto, Precision::kBf16});
  EXPECT_EQ(fp32.precision(), Precision::kFp32);
  EXPECT_EQ(bf16.precision(), Precision::kBf16);
  const Forecast a = observe_then_predict(fp32, 0, 4);
  const Forecast b = observe_then_predict(bf16, 0, 4);
  std::printf("[bf16] forecast codes agree with fp32: %.4f\n", token_agreement(a, b));
  EXPECT_GE(token_agreement(a, b), 0.98);  // 0.9933 measured (golden small model, 4 frames)
  EXPECT_NE(a.logits, b.logits);
  if (bf16.isa() == KernelIsa::kAvx512) {
    Session portable(model(), {1, 0, KernelIsa::kPortable, Precision::kBf16});
    const Forecast c = observe_then_predict(portable, 0, 4);
    std::printf("[bf16] portable bf16 agrees with AVX512_BF16: %.4f\n", token_agreement(b, c));
    EXPECT_GE(token_agreement(b, c), 0.99);
  }
  ::setenv("OCCWM_PRECISION", "bf16", 1);
  Session from_env(model(), {1, 0});
  ::unsetenv("OCCWM_PRECISION");
  EXPECT_EQ(from_env.precision(), Precision::kBf16);
  EXPECT_THROW(Session(model(), {1, 0, KernelIsa::kAuto, static_cast<Precision>(7)}),
               std::invalid_argument);
}

TEST(Session, ArenaBreakdownAddsUp) {
  for (const char* preset : {"small", "paper"}) {
    const auto m = Model::from_graph(golden_graph(preset).graph);
    for (int r : {0, 1, 6}) {
      const engine::ArenaBreakdown b = engine::arena_breakdown(*m, {1, r});
      EXPECT_EQ(b.total, Session::arena_bytes(*m, {1, r}));
      EXPECT_GE(b.total, b.state + b.rollout + b.scratch);
      if (r == 1) {
        EXPECT_EQ(b.rollout, 0u);
      }
      auto mib = [](size_t x) { return static_cast<double>(x) / 1048576.0; };
      std::printf(
          "[arena] %s max_rollout %d: total %.2f MiB = state %.2f + rollout %.2f + "
          "activations %.2f (encoder %.2f, decoder %.2f, world %.2f)\n",
          preset, r, mib(b.total), mib(b.state), mib(b.rollout), mib(b.scratch), mib(b.encoder),
          mib(b.decoder), mib(b.world));
    }
  }
}

}  // namespace
}  // namespace occwm::testing
