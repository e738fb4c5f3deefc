// The step path allocates nothing: this binary replaces the global operator new/delete (and,
// outside the sanitizers, malloc & co.) with counting versions and runs every step call,
// error paths included, with 2 OpenMP threads after a warm-up.
#include <gtest/gtest.h>

#include <vector>

#include "test_aligned_model.h"
#include "test_alloc_counter.h"
#include "test_geo_model.h"
#include "test_session_util.h"

namespace occwm::testing {
namespace {

using Counting = AllocationCounter;

TEST(NoAllocation, CounterSeesAllocations) {
  long n = 0;
  {
    Counting c;
    auto* v = new std::vector<int>(100);
    n = c.count();
    delete v;
  }
  EXPECT_GE(n, 1);
}

TEST(NoAllocation, StepsAllocateNothing) {
  for (const auto& [variant, precision] :
       {std::pair{"roboocc", Precision::kFp32}, std::pair{"occworld", Precision::kFp32},
        std::pair{"roboocc", Precision::kBf16}}) {
    const auto m = small_model(variant);
    Session s(m, {2, 0, KernelIsa::kAuto, precision});
    const auto labels = stream_labels(0);
    const auto labels1 = stream_labels(1);
    const auto bad_labels = [&] {
      auto l = labels;
      l[77] = 13;
      return l;
    }();
    const std::vector<FramePose> future = {stream_pose(2), stream_pose(3), stream_pose(4)};
    Forecast f(*m, 3);
    Forecast one(*m, 1);
    std::vector<std::int32_t> tokens(m->token_count());
    std::vector<std::uint8_t> decoded(m->voxel_count());
    std::vector<std::uint8_t> short_labels(100);
    std::vector<float> class_logits(static_cast<size_t>(m->voxel_count()) * m->num_classes());
    FramePose broken = stream_pose(1);
    broken.cam_to_world[0] = 2.0;
    auto steps = [&] {
      EXPECT_TRUE(s.observe(labels, stream_pose(0)));
      EXPECT_TRUE(s.observe(labels1, stream_pose(1)));
      EXPECT_TRUE(s.predict(stream_pose(2), one.buffers()));
      EXPECT_TRUE(s.observe_tokens(s.last_tokens(), stream_pose(2)));
      EXPECT_TRUE(s.rollout(future, f.buffers()));
      EXPECT_TRUE(s.encode(labels, tokens));
      EXPECT_TRUE(s.decode(tokens, decoded, {}, class_logits));
      EXPECT_FALSE(s.observe(bad_labels, stream_pose(3)));
      EXPECT_FALSE(s.observe(labels, broken));
      EXPECT_FALSE(s.predict(stream_pose(3), ForecastBuffers{short_labels, {}, {}, {}}));
      s.reset();
      EXPECT_FALSE(s.predict(stream_pose(3), one.buffers()));
    };
    steps();  // warm-up (OpenMP thread team, first-touch pages)
    long n = 0;
    {
      Counting c;
      steps();
      n = c.count();
    }
    EXPECT_EQ(n, 0) << variant << " " << precision_name(precision)
                    << ": heap allocations on the step path";
  }
}

TEST(NoAllocation, GeometryHeadStepsAllocateNothing) {
  for (int kind : {0, 1, 2}) {  // one-frame head, with token input, a 3-frame history head
    GeoWeights o = kind == 2 ? history_head(3) : GeoWeights{};
    o.token_input = kind == 1;
    const bool token_input = o.token_input;
    const auto m = geo_model(o);
    Session s(m, with_world(2));  // the steps below feed tokens back
    const auto labels = stream_labels(0);
    const auto labels1 = stream_labels(1);
    const std::vector<FramePose> future = {stream_pose(2), stream_pose(3), stream_pose(4)};
    Forecast f(*m, 3);
    Forecast one(*m, 1);
    auto steps = [&] {
      EXPECT_TRUE(s.observe(labels, stream_pose(0)));
      EXPECT_TRUE(s.observe(labels1, stream_pose(1)));
      EXPECT_TRUE(s.predict(stream_pose(2), one.buffers()));
      EXPECT_TRUE(s.observe_forecast(one.tokens, one.labels, stream_pose(2)));
      EXPECT_TRUE(s.observe_tokens(s.last_tokens(), stream_pose(3)));
      EXPECT_TRUE(s.rollout(future, f.buffers()));
      s.reset();
    };
    steps();
    long n = 0;
    {
      Counting c;
      steps();
      n = c.count();
    }
    EXPECT_EQ(n, 0) << "head kind " << kind << " (token_input " << token_input
                    << "): heap allocations on the step path";
    if (token_input) continue;
    // A warp-only head's default session (the model decides: no world model), labels only.
    Session d(m, SessionParams{2, 0});
    ASSERT_FALSE(d.runs_world_model());
    std::vector<std::uint8_t> out(static_cast<std::size_t>(m->voxel_count()) * 3);
    const std::span<std::uint8_t> out1(out.data(), static_cast<std::size_t>(m->voxel_count()));
    auto plain = [&] {
      EXPECT_TRUE(d.observe(labels, stream_pose(0)));
      EXPECT_TRUE(d.observe(labels1, stream_pose(1)));
      EXPECT_TRUE(d.predict(stream_pose(2), {out1, {}, {}, {}}));
      EXPECT_TRUE(d.observe_forecast({}, out1, stream_pose(2)));
      EXPECT_TRUE(d.rollout(future, {out, {}, {}, {}}));
      d.reset();
    };
    plain();
    {
      Counting c;
      plain();
      n = c.count();
    }
    EXPECT_EQ(n, 0) << "head kind " << kind << ", default session: heap allocations";
  }
}

TEST(NoAllocation, AlignedModelStepsAllocateNothing) {
  for (bool world : {true, false}) {
    AlignedWeights o;
    o.fusion_dilations = {1, 2};
    const auto m = aligned_model(o);
    SessionParams p;
    p.threads = 2;
    p.world_model = world;
    Session s(m, p);
    const auto labels = stream_labels(0);
    const auto labels1 = stream_labels(1);
    const std::vector<FramePose> future = {stream_pose(2), stream_pose(3), stream_pose(4)};
    std::vector<std::uint8_t> one(static_cast<std::size_t>(m->voxel_count()));
    std::vector<std::uint8_t> three(3 * one.size());
    std::vector<float> probs(one.size() * static_cast<std::size_t>(m->num_classes()));
    std::vector<std::int32_t> tokens(static_cast<std::size_t>(m->token_count()));
    auto steps = [&] {
      EXPECT_TRUE(s.observe(labels, stream_pose(0)));
      EXPECT_TRUE(s.observe(labels1, stream_pose(1)));
      EXPECT_TRUE(s.predict(stream_pose(2), {one, probs, {}, {}}));
      EXPECT_TRUE(s.observe_forecast({}, one, stream_pose(2)));
      EXPECT_TRUE(s.rollout(future, {three, {}, {}, {}}));
      EXPECT_FALSE(s.encode(labels, tokens));
      EXPECT_FALSE(s.predict(stream_pose(3), {one, {}, tokens, {}}));
      s.reset();
    };
    steps();
    long n = 0;
    {
      Counting c;
      steps();
      n = c.count();
    }
    EXPECT_EQ(n, 0) << "aligned model (world model " << world << "): heap allocations";
  }
}

}  // namespace
}  // namespace occwm::testing
