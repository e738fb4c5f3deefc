// Perception faults (session.h SessionParams, docs/runtime.md "Perception faults"): a pose jump
// (relocalisation) resets, is refused or is ignored as the policy says; an all-unknown frame is
// skipped like a missed frame or observed; a missed frame is no call at all and is caught by the
// jump check when the motion across it is too large. Each leaves the session in the documented
// state, which the caller sees in last_observe() and faults().
#include <gtest/gtest.h>

#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "test_aligned_model.h"
#include "test_session_util.h"

namespace occwm::testing {
namespace {

std::vector<std::uint8_t> predict_labels(Session& s, const FramePose& at) {
  std::vector<std::uint8_t> l(static_cast<std::size_t>(s.model().voxel_count()));
  EXPECT_TRUE(s.predict(at, {l, {}, {}, {}}));
  return l;
}

// stream_pose(t) moved by `metres` along the world's x.
FramePose teleported(int t, double metres) {
  FramePose p = stream_pose(t);
  p.cam_to_world[3] += metres;
  p.grid_to_world[3] += metres;
  return p;
}

std::shared_ptr<const Model> model() {
  AlignedWeights w;
  w.history = 4;
  static const auto m = aligned_model(w);
  return m;
}

TEST(SessionFaults, PoseJumpResetsTheStreamAndSaysSo) {
  Session s(model()), fresh(model());
  for (int t = 0; t < 5; ++t) ASSERT_TRUE(s.observe(stream_labels(t), stream_pose(t)));
  EXPECT_EQ(s.last_observe(), ObserveOutcome::kObserved);
  ASSERT_TRUE(s.observe(stream_labels(5), teleported(5, 3.0)));
  EXPECT_EQ(s.last_observe(), ObserveOutcome::kResetByPoseJump);
  EXPECT_EQ(s.frames_observed(), 1);
  EXPECT_EQ(s.faults().pose_jump_resets, 1);
  // The same as a session that starts with that frame.
  ASSERT_TRUE(fresh.observe(stream_labels(5), teleported(5, 3.0)));
  EXPECT_EQ(predict_labels(s, teleported(6, 3.0)), predict_labels(fresh, teleported(6, 3.0)));
  // A turn beyond the rotation limit counts too.
  SessionParams p;
  p.pose_jump_rotation_deg = 2.0;  // the stream turns 3 degrees per frame
  Session turn(model(), p);
  ASSERT_TRUE(turn.observe(stream_labels(0), stream_pose(0)));
  ASSERT_TRUE(turn.observe(stream_labels(1), stream_pose(1)));
  EXPECT_EQ(turn.last_observe(), ObserveOutcome::kResetByPoseJump);
}

TEST(SessionFaults, PoseJumpRefusedLeavesTheSessionAsItWas) {
  SessionParams p;
  p.pose_jump = PoseJumpPolicy::kRefuse;
  Session s(model(), p), twin(model(), p);
  for (int t = 0; t < 5; ++t) {
    ASSERT_TRUE(s.observe(stream_labels(t), stream_pose(t)));
    ASSERT_TRUE(twin.observe(stream_labels(t), stream_pose(t)));
  }
  const Status st = s.observe(stream_labels(5), teleported(5, 3.0));
  EXPECT_EQ(st.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(std::string(st.message()).find("moved 3"), std::string::npos) << st.message();
  EXPECT_NE(std::string(st.message()).find("relocalisation"), std::string::npos);
  EXPECT_EQ(s.faults().pose_jumps_refused, 1);
  EXPECT_EQ(s.last_observe(), ObserveOutcome::kObserved);  // the previous call's
  EXPECT_EQ(s.frames_observed(), 5);
  EXPECT_EQ(predict_labels(s, stream_pose(5)), predict_labels(twin, stream_pose(5)));
  // After an explicit reset the new place is accepted.
  s.reset();
  EXPECT_TRUE(s.observe(stream_labels(5), teleported(5, 3.0)));
}

TEST(SessionFaults, PoseJumpIgnoredIsFused) {
  SessionParams p;
  p.pose_jump = PoseJumpPolicy::kIgnore;
  Session s(model(), p);
  for (int t = 0; t < 5; ++t) ASSERT_TRUE(s.observe(stream_labels(t), stream_pose(t)));
  ASSERT_TRUE(s.observe(stream_labels(5), teleported(5, 3.0)));
  EXPECT_EQ(s.last_observe(), ObserveOutcome::kObserved);
  EXPECT_EQ(s.frames_observed(), 6);
  EXPECT_EQ(s.faults().pose_jump_resets + s.faults().pose_jumps_refused, 0);
}

TEST(SessionFaults, AllUnknownFrameIsSkippedOrObserved) {
  const std::vector<std::uint8_t> unknown(60 * 60 * 36, 255);
  Session s(model()), twin(model());
  for (int t = 0; t < 3; ++t) {
    ASSERT_TRUE(s.observe(stream_labels(t), stream_pose(t)));
    ASSERT_TRUE(twin.observe(stream_labels(t), stream_pose(t)));
  }
  ASSERT_TRUE(s.observe(unknown, stream_pose(3)));
  EXPECT_EQ(s.last_observe(), ObserveOutcome::kSkippedUnknown);
  EXPECT_EQ(s.frames_observed(), 3);
  EXPECT_EQ(s.faults().unknown_frames_skipped, 1);
  EXPECT_EQ(predict_labels(s, stream_pose(4)), predict_labels(twin, stream_pose(4)));
  // The first frame of a stream too: nothing is observed.
  Session empty(model());
  ASSERT_TRUE(empty.observe(unknown, stream_pose(0)));
  EXPECT_EQ(empty.frames_observed(), 0);
  EXPECT_EQ(empty.predict(stream_pose(1), {}).code(), StatusCode::kFailedPrecondition);
  SessionParams p;
  p.unknown_frame = UnknownFramePolicy::kObserve;
  Session obs(model(), p);
  ASSERT_TRUE(obs.observe(unknown, stream_pose(0)));
  EXPECT_EQ(obs.last_observe(), ObserveOutcome::kObserved);
  EXPECT_EQ(obs.frames_observed(), 1);
}

TEST(SessionFaults, MissedFramesAreNoCallAndALongGapIsAJump) {
  // Frames 0, 1, 2, 4: the world step of frame 2 is conditioned on the motion 2 -> 4.
  Session s(model());
  for (int t : {0, 1, 2, 4}) ASSERT_TRUE(s.observe(stream_labels(t), stream_pose(t)));
  EXPECT_EQ(s.last_observe(), ObserveOutcome::kObserved);
  EXPECT_EQ(s.frames_observed(), 4);
  // 36 frames missed: 3.8 m and 108 degrees: beyond the limits, a new stream.
  ASSERT_TRUE(s.observe(stream_labels(40), stream_pose(40)));
  EXPECT_EQ(s.last_observe(), ObserveOutcome::kResetByPoseJump);
  EXPECT_EQ(s.frames_observed(), 1);
}

TEST(SessionFaults, ForecastsFedBackAndTokensFollowTheirOwnRules) {
  // observe_forecast feeds the caller's plan: no jump check.
  Session s(model());
  ASSERT_TRUE(s.observe(stream_labels(0), stream_pose(0)));
  ASSERT_TRUE(s.observe_forecast({}, stream_labels(1), teleported(1, 3.0)));
  EXPECT_EQ(s.frames_observed(), 2);
  // observe_tokens: the jump check (tokens are never "all unknown").
  const auto paper = small_model();
  Session t(paper);
  ASSERT_TRUE(t.observe_tokens(stream_tokens(0), stream_pose(0)));
  ASSERT_TRUE(t.observe_tokens(stream_tokens(1), teleported(1, 3.0)));
  EXPECT_EQ(t.last_observe(), ObserveOutcome::kResetByPoseJump);
  EXPECT_EQ(t.frames_observed(), 1);
}

TEST(SessionFaults, BadPolicyParamsAreRefusedAtCreation) {
  SessionParams p;
  p.pose_jump_translation_m = 0.0;
  EXPECT_THROW(Session(model(), p), std::invalid_argument);
  p = {};
  p.pose_jump_rotation_deg = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(Session(model(), p), std::invalid_argument);
  p = {};
  p.pose_jump = static_cast<PoseJumpPolicy>(7);
  EXPECT_THROW(Session(model(), p), std::invalid_argument);
  p = {};
  p.unknown_frame = static_cast<UnknownFramePolicy>(9);
  EXPECT_THROW(Session(model(), p), std::invalid_argument);
}

}  // namespace
}  // namespace occwm::testing
