// Sessions of a roboocc-aligned model (no tokenizer, the history warped into each forecast's
// grid): the ablation, thread-count invariance, the speculative step's reuse, rollouts equal to
// streaming forecasts fed back, reset, and the token calls refused.
#include <gtest/gtest.h>

#include <vector>

#include "occwm/model_graph.h"
#include "test_aligned_model.h"
#include "test_session_util.h"

namespace occwm::testing {
namespace {

struct Out {
  std::vector<std::uint8_t> labels;
  std::vector<float> probs;
  Out(const Model& m, int k)
      : labels(static_cast<std::size_t>(k) * m.voxel_count()),
        probs(static_cast<std::size_t>(k) * m.voxel_count() * m.num_classes()) {}
  ForecastBuffers buffers() { return {labels, probs, {}, {}}; }
  bool operator==(const Out& o) const { return labels == o.labels && probs == o.probs; }
};

// Observes frames 0..n-1 of the test stream, then forecasts frame n (predict) and frames n..n+2
// (rollout).
std::pair<Out, Out> run_stream(const std::shared_ptr<const Model>& m, const SessionParams& p,
                               int n = 5) {
  Session s(m, p);
  for (int t = 0; t < n; ++t) EXPECT_TRUE(s.observe(stream_labels(t), stream_pose(t)));
  Out one(*m, 1), three(*m, 3);
  EXPECT_TRUE(s.predict(stream_pose(n), one.buffers()));
  const std::vector<FramePose> future = {stream_pose(n), stream_pose(n + 1), stream_pose(n + 2)};
  EXPECT_TRUE(s.rollout(future, three.buffers()));
  return {one, three};
}

int differing(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b) {
  int n = 0;
  for (std::size_t i = 0; i < a.size(); ++i) n += a[i] != b[i];
  return n;
}

TEST(AlignedSession, ModelWithoutTokensLoadsAndReportsItsTable) {
  const auto m = aligned_model();
  EXPECT_TRUE(m->has_world_model());
  EXPECT_FALSE(m->graph().has_tokenizer);
  EXPECT_EQ(m->num_classes(), 13);
  EXPECT_EQ(m->token_count(), 900);
  EXPECT_EQ(m->codebook_size(), 0);
}

TEST(AlignedSession, ZeroOutputIsTheAblationAndTrainedOutputIsNot) {
  SessionParams with, without;
  without.world_model = false;
  AlignedWeights zo;
  zo.zero_out = true;
  const auto zero = aligned_model(zo);
  EXPECT_TRUE(run_stream(zero, with) == run_stream(zero, without));
  const auto m = aligned_model();
  const auto a = run_stream(m, with), b = run_stream(m, without);
  EXPECT_GT(differing(a.first.labels, b.first.labels), m->voxel_count() / 100)
      << "the world model's output changes no voxel";
  // The ablation does not depend on the world model's weights.
  EXPECT_TRUE(run_stream(zero, without) == b);
}

TEST(AlignedSession, LabelsDoNotDependOnTheThreadCount) {
  const auto m = aligned_model();
  SessionParams one, two;
  two.threads = 2;
  EXPECT_TRUE(run_stream(m, one) == run_stream(m, two));
  AlignedWeights po;
  po.prior_known = false;
  po.fusion_hidden = 0;
  const auto plain = aligned_model(po);
  EXPECT_TRUE(run_stream(plain, one) == run_stream(plain, two));
  AlignedWeights blocks;
  blocks.fusion_dilations = {1, 2};
  const auto context = aligned_model(blocks);
  const auto with_blocks = run_stream(context, one);
  EXPECT_TRUE(with_blocks == run_stream(context, two));
  EXPECT_GT(differing(with_blocks.first.labels, run_stream(m, one).first.labels), 0)
      << "the voxel-context blocks change no voxel";
}

TEST(AlignedSession, PredictBeforeObserveChangesNothing) {
  const auto m = aligned_model();
  Session a(m), b(m), c(m);
  Out pa(*m, 1), pb(*m, 1), pc(*m, 1);
  for (int t = 0; t < 6; ++t) {
    if (t > 0) {
      ASSERT_TRUE(a.predict(stream_pose(t), pa.buffers()));      // reused by the observe
      ASSERT_TRUE(c.predict(stream_pose(t + 3), pc.buffers()));  // another pose: recomputed
    }
    ASSERT_TRUE(a.observe(stream_labels(t), stream_pose(t)));
    ASSERT_TRUE(b.observe(stream_labels(t), stream_pose(t)));
    ASSERT_TRUE(c.observe(stream_labels(t), stream_pose(t)));
  }
  ASSERT_TRUE(a.predict(stream_pose(6), pa.buffers()));
  ASSERT_TRUE(b.predict(stream_pose(6), pb.buffers()));
  ASSERT_TRUE(c.predict(stream_pose(6), pc.buffers()));
  EXPECT_TRUE(pa == pb);
  EXPECT_TRUE(pc == pb);
  EXPECT_EQ(a.world_steps(), 5);
}

TEST(AlignedSession, RolloutEqualsForecastsFedBack) {
  const auto m = aligned_model();
  Session s(m), r(m);
  for (int t = 0; t < 4; ++t) {
    ASSERT_TRUE(s.observe(stream_labels(t), stream_pose(t)));
    ASSERT_TRUE(r.observe(stream_labels(t), stream_pose(t)));
  }
  const std::vector<FramePose> future = {stream_pose(4), stream_pose(5), stream_pose(6)};
  Out roll(*m, 3);
  ASSERT_TRUE(r.rollout(future, roll.buffers()));
  // The committed state is untouched: the same rollout again gives the same forecasts.
  Out again(*m, 3);
  ASSERT_TRUE(r.rollout(future, again.buffers()));
  EXPECT_TRUE(roll == again);
  const std::size_t v = static_cast<std::size_t>(m->voxel_count());
  const std::size_t pv = v * static_cast<std::size_t>(m->num_classes());
  for (int j = 0; j < 3; ++j) {
    Out one(*m, 1);
    ASSERT_TRUE(s.predict(future[static_cast<std::size_t>(j)], one.buffers()));
    EXPECT_TRUE(std::equal(one.labels.begin(), one.labels.end(), roll.labels.begin() + j * v))
        << "step " << j;
    EXPECT_TRUE(std::equal(one.probs.begin(), one.probs.end(), roll.probs.begin() + j * pv))
        << "step " << j;
    ASSERT_TRUE(s.observe_forecast({}, one.labels, future[static_cast<std::size_t>(j)]));
  }
}

TEST(AlignedSession, ResetStartsAnew) {
  const auto m = aligned_model();
  Session s(m);
  Out first(*m, 1), second(*m, 1);
  for (int round = 0; round < 2; ++round) {
    for (int t = 0; t < 3; ++t) ASSERT_TRUE(s.observe(stream_labels(t + 2), stream_pose(t)));
    ASSERT_TRUE(s.predict(stream_pose(3), (round == 0 ? first : second).buffers()));
    s.reset();
  }
  EXPECT_TRUE(first == second);
}

TEST(AlignedSession, TokenCallsAreRefused) {
  const auto m = aligned_model();
  Session s(m);
  std::vector<std::int32_t> tokens(static_cast<std::size_t>(m->token_count()));
  std::vector<std::uint8_t> labels(static_cast<std::size_t>(m->voxel_count()));
  EXPECT_EQ(s.encode(stream_labels(0), tokens).code(), StatusCode::kUnsupported);
  EXPECT_EQ(s.decode(tokens, labels).code(), StatusCode::kUnsupported);
  EXPECT_EQ(s.observe_tokens(tokens, stream_pose(0)).code(), StatusCode::kUnsupported);
  ASSERT_TRUE(s.observe(stream_labels(0), stream_pose(0)));
  EXPECT_TRUE(s.last_tokens().empty());
  EXPECT_EQ(s.predict(stream_pose(1), {labels, {}, tokens, {}}).code(), StatusCode::kUnsupported);
  EXPECT_EQ(s.observe_forecast(tokens, labels, stream_pose(1)).code(), StatusCode::kUnsupported);
  EXPECT_EQ(s.frames_observed(), 1);  // nothing refused changed the session
  EXPECT_TRUE(s.predict(stream_pose(1), {labels, {}, {}, {}}));
}

}  // namespace
}  // namespace occwm::testing
