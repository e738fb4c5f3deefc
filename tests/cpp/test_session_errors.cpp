// Bad input and calls in the wrong order: a Status with a message, and the session unchanged
// (its later forecasts equal those of a session that never saw the bad call).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "occwm/model_graph.h"
#include "test_session_util.h"

namespace occwm::testing {
namespace {

const std::shared_ptr<const Model>& model() {
  static const auto m = small_model();
  return m;
}

// Two frames in, then a forecast.
Forecast finish(Session& s) {
  for (int t = 0; t < 2; ++t) EXPECT_TRUE(s.observe(stream_labels(t), stream_pose(t)));
  Forecast f(*model(), 1, false);
  EXPECT_TRUE(s.predict(stream_pose(2), f.buffers()));
  return f;
}

// Runs `bad` on a session that has seen frame 0 and checks it fails with `code` and leaves the
// session as it was.
template <class Bad>
void expect_refused(StatusCode code, const std::string& fragment, Bad bad) {
  Session probe(model()), clean(model());
  ASSERT_TRUE(probe.observe(stream_labels(0), stream_pose(0)));
  ASSERT_TRUE(clean.observe(stream_labels(0), stream_pose(0)));
  const Status st = bad(probe);
  EXPECT_FALSE(st.is_ok());
  EXPECT_EQ(st.code(), code) << st.message();
  EXPECT_NE(std::string(st.message()).find(fragment), std::string::npos) << st.message();
  EXPECT_EQ(probe.frames_observed(), 1);
  EXPECT_EQ(probe.world_steps(), 0);
  // continue both from frame 1
  for (Session* s : {&probe, &clean}) ASSERT_TRUE(s->observe(stream_labels(1), stream_pose(1)));
  Forecast a(*model(), 1, false), b(*model(), 1, false);
  ASSERT_TRUE(probe.predict(stream_pose(2), a.buffers()));
  ASSERT_TRUE(clean.predict(stream_pose(2), b.buffers()));
  EXPECT_EQ(a, b) << "the refused call changed the session";
}

TEST(BadInput, WrongLabelBufferSize) {
  expect_refused(StatusCode::kInvalidArgument, "expected 129600", [](Session& s) {
    auto l = stream_labels(1);
    l.pop_back();
    return s.observe(l, stream_pose(1));
  });
}

TEST(BadInput, LabelOutOfRange) {
  for (int v : {12, 100, 254}) {
    expect_refused(StatusCode::kInvalidArgument, "voxel 4242 is " + std::to_string(v),
                   [v](Session& s) {
                     auto l = stream_labels(1);
                     l[4242] = static_cast<std::uint8_t>(v);
                     return s.observe(l, stream_pose(1));
                   });
  }
}

TEST(BadInput, NonFinitePose) {
  for (double bad :
       {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    expect_refused(StatusCode::kInvalidArgument, "not finite", [bad](Session& s) {
      FramePose p = stream_pose(1);
      p.grid_to_world[7] = bad;
      return s.observe(stream_labels(1), p);
    });
  }
}

// Huge translations (fuzz_session fed 1e30 m: the pose features overflowed to NaN inside the
// network) are refused, in any pose a call takes.
TEST(BadInput, HugeTranslations) {
  expect_refused(StatusCode::kInvalidArgument, "translation 1e+30 m is beyond", [](Session& s) {
    FramePose p = stream_pose(1);
    p.cam_to_world[3] = 1e30;
    return s.observe(stream_labels(1), p);
  });
  expect_refused(StatusCode::kInvalidArgument, "grid_to_world: translation", [](Session& s) {
    FramePose p = stream_pose(1);
    p.grid_to_world[11] = -2e6;
    Forecast f(*model(), 1, false);
    return s.predict(p, f.buffers());
  });
  Session ok(model());  // 100 km is still a pose
  FramePose far = stream_pose(0);
  far.cam_to_world[3] += 1e5;
  far.grid_to_world[3] += 1e5;
  EXPECT_TRUE(ok.observe(stream_labels(0), far));
}

TEST(BadInput, NonRigidPoses) {
  expect_refused(StatusCode::kInvalidArgument, "not orthonormal", [](Session& s) {
    FramePose p = stream_pose(1);
    for (int i : {0, 1, 2}) p.cam_to_world[i * 4] *= 1.1;  // a scaled column
    return s.observe(stream_labels(1), p);
  });
  expect_refused(StatusCode::kInvalidArgument, "determinant", [](Session& s) {
    FramePose p = stream_pose(1);
    for (int i : {0, 1, 2}) p.grid_to_world[i * 4] *= -1.0;  // a reflection
    return s.observe(stream_labels(1), p);
  });
  expect_refused(StatusCode::kInvalidArgument, "last row", [](Session& s) {
    FramePose p = stream_pose(1);
    p.cam_to_world[14] = 0.5;
    return s.observe(stream_labels(1), p);
  });
  expect_refused(StatusCode::kInvalidArgument, "pose 1", [](Session& s) {
    std::vector<FramePose> future = {stream_pose(1), stream_pose(2)};
    future[1].cam_to_world[5] = 3.0;
    Forecast f(*model(), 2, false);
    return s.rollout(future, f.buffers());
  });
}

TEST(BadInput, TokensOutOfRangeOrWrongCount) {
  expect_refused(StatusCode::kInvalidArgument, "token 5 is 512", [](Session& s) {
    auto t = stream_tokens(1);
    t[5] = 512;
    return s.observe_tokens(t, stream_pose(1));
  });
  expect_refused(StatusCode::kInvalidArgument, "token 0 is -1", [](Session& s) {
    auto t = stream_tokens(1);
    t[0] = -1;
    return s.observe_tokens(t, stream_pose(1));
  });
  expect_refused(StatusCode::kInvalidArgument, "899 tokens", [](Session& s) {
    auto t = stream_tokens(1);
    t.pop_back();
    return s.observe_tokens(t, stream_pose(1));
  });
}

TEST(BadInput, ForecastBuffersOfTheWrongSize) {
  expect_refused(StatusCode::kInvalidArgument, "forecast labels", [](Session& s) {
    std::vector<std::uint8_t> labels(100);
    return s.predict(stream_pose(1), {labels, {}, {}, {}});
  });
  expect_refused(StatusCode::kInvalidArgument, "forecast tokens", [](Session& s) {
    std::vector<std::int32_t> tokens(900);  // one frame for a 2-step rollout
    const std::vector<FramePose> future = {stream_pose(1), stream_pose(2)};
    return s.rollout(future, {{}, {}, tokens, {}});
  });
  expect_refused(StatusCode::kInvalidArgument, "class_probs", [](Session& s) {
    std::vector<float> probs(129600);
    return s.predict(stream_pose(1), {{}, probs, {}, {}});
  });
  expect_refused(StatusCode::kInvalidArgument, "no poses",
                 [](Session& s) { return s.rollout({}, {}); });
}

TEST(BadInput, StatelessCallsCheckTheirBuffers) {
  expect_refused(StatusCode::kInvalidArgument, "tokens buffer", [](Session& s) {
    std::vector<std::int32_t> tokens(10);
    return s.encode(stream_labels(0), tokens);
  });
  expect_refused(StatusCode::kInvalidArgument, "labels buffer", [](Session& s) {
    std::vector<std::uint8_t> out(5);
    return s.decode(stream_tokens(0), out);
  });
}

TEST(WrongOrder, ForecastBeforeAnyObserve) {
  Session s(model()), clean(model());
  Forecast f(*model(), 1, false);
  const Status st = s.predict(stream_pose(0), f.buffers());
  EXPECT_EQ(st.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(std::string(st.message()).find("observe"), std::string::npos);
  const std::vector<FramePose> future = {stream_pose(0)};
  EXPECT_EQ(s.rollout(future, f.buffers()).code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(s.frames_observed(), 0);
  EXPECT_EQ(finish(s), finish(clean));
  s.reset();
  EXPECT_EQ(s.predict(stream_pose(0), f.buffers()).code(), StatusCode::kFailedPrecondition);
}

TEST(WrongOrder, TokenizerOnlyModelCannotForecast) {
  auto g = std::make_shared<ModelGraph>(model()->graph());
  g->has_world_model = false;
  g->world = {};
  const auto tok_only = Model::from_graph(g);
  EXPECT_FALSE(tok_only->has_world_model());
  EXPECT_EQ(tok_only->history_window(), 0);
  EXPECT_LT(Session::arena_bytes(*tok_only, {}), Session::arena_bytes(*model(), {}));
  Session s(tok_only);
  ASSERT_TRUE(s.observe(stream_labels(0), stream_pose(0)));
  ASSERT_TRUE(s.observe(stream_labels(1), stream_pose(1)));
  Forecast f(*tok_only, 1, false);
  EXPECT_EQ(s.predict(stream_pose(2), f.buffers()).code(), StatusCode::kUnsupported);
  // its tokens are the full model's tokens
  Session full(model());
  ASSERT_TRUE(full.observe(stream_labels(1), stream_pose(1)));
  EXPECT_TRUE(
      std::equal(s.last_tokens().begin(), s.last_tokens().end(), full.last_tokens().begin()));
}

TEST(BadParams, SessionCreationRefusesBadParams) {
  EXPECT_THROW(Session(model(), {0}), std::invalid_argument);
  EXPECT_THROW(Session(model(), {1, -1}), std::invalid_argument);
  EXPECT_THROW(Session(nullptr), std::invalid_argument);
  SessionParams bad_isa;
  bad_isa.isa = static_cast<KernelIsa>(17);
  EXPECT_THROW(Session(model(), bad_isa), std::invalid_argument);
}

TEST(BadParams, ModelRefusesInconsistentGraphs) {
  auto g = std::make_shared<ModelGraph>(model()->graph());
  g->world.encoder[0].temporal.ccsa.attn.heads = 3;
  EXPECT_THROW(Model::from_graph(g), std::invalid_argument);
  auto h = std::make_shared<ModelGraph>(model()->graph());
  h->tokenizer.enc_conv_in.weight.data = nullptr;
  EXPECT_THROW(Model::from_graph(h), std::invalid_argument);
  auto w = std::make_shared<ModelGraph>(model()->graph());
  w->world.attn_window = 100000;
  for (auto& l : w->world.encoder) l.temporal.ccsa.attn.window = 100000;
  EXPECT_THROW(Model::from_graph(w), std::invalid_argument);
  EXPECT_THROW(Model::from_graph(nullptr), std::invalid_argument);
}

}  // namespace
}  // namespace occwm::testing
