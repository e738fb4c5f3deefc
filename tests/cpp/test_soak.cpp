// A long stream (issue 13 part 4): observe + predict every step, a 6-step rollout every 50, the
// scene looped, on one Session. Checks that nothing accumulates:
// - resident memory after warm-up grows by less than 1 MiB;
// - the steps allocate nothing (test_alloc_counter.h counts every heap allocation);
// - the last forecast is bit-identical to a fresh session's fed only the last R + 1 frames,
//   R = Model::receptive_field() (the look-back of every causal conv and attention window
//   stacked): no state outlives what the model says.
// OCCWM_SOAK_STEPS sets the length (ctest: 1,000; scripts/soak.sh: 10,000, docs/reliability.md).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <vector>

#include "test_alloc_counter.h"
#include "test_session_util.h"

namespace occwm::testing {
namespace {

constexpr int kLoop = 40;          // the scene: 40 poses (the 4 golden frames cycled), looped
constexpr int kRolloutEvery = 50;  // a 6-step rollout every 50 steps
constexpr int kRolloutSteps = 6;
constexpr int kWarmup = 200;

int soak_steps() {
  const char* env = std::getenv("OCCWM_SOAK_STEPS");
  const int n = env != nullptr ? std::atoi(env) : 1000;
  return n > kWarmup ? n : 1000;
}

FramePose scene_pose(int t) { return stream_pose(t % kLoop); }

// Resident set size in bytes, read without allocating (/proc/self/statm, second field).
long resident_bytes() {
  const int fd = ::open("/proc/self/statm", O_RDONLY | O_CLOEXEC);
  if (fd < 0) return -1;
  char buf[128];
  const ::ssize_t n = ::read(fd, buf, sizeof buf - 1);
  ::close(fd);
  if (n <= 0) return -1;
  buf[n] = '\0';
  long size = 0, resident = 0;
  if (std::sscanf(buf, "%ld %ld", &size, &resident) != 2) return -1;
  return resident * ::sysconf(_SC_PAGESIZE);
}

TEST(Soak, LongStreamKeepsMemoryFlatAllocatesNothingAndForgetsBeyondItsReceptiveField) {
  const auto m = small_model();
  const int r = m->receptive_field();
  const int steps = soak_steps();
  ASSERT_GT(steps, r + 1);
  // All inputs prepared up front (the loop must not allocate).
  std::vector<std::vector<std::uint8_t>> frames;
  for (int i = 0; i < 4; ++i) frames.push_back(stream_labels(i));
  std::vector<FramePose> poses;
  for (int t = 0; t < kLoop; ++t) poses.push_back(scene_pose(t));
  std::vector<FramePose> future(kRolloutSteps);
  Forecast one(*m, 1, false), six(*m, kRolloutSteps, false);

  Session s(m, {1, kRolloutSteps});
  int failures = 0;
  auto step = [&](int t) {
    failures += s.observe(frames[t % 4], poses[t % kLoop]) ? 0 : 1;
    failures += s.predict(poses[(t + 1) % kLoop], one.buffers()) ? 0 : 1;
    if (t % kRolloutEvery == kRolloutEvery - 1) {
      for (int k = 0; k < kRolloutSteps; ++k) future[k] = poses[(t + 1 + k) % kLoop];
      failures += s.rollout(future, six.buffers()) ? 0 : 1;
    }
  };
  for (int t = 0; t < kWarmup; ++t) step(t);
  const long rss_start = resident_bytes();
  long allocations = 0;
  {
    AllocationCounter counter;
    for (int t = kWarmup; t < steps; ++t) step(t);
    allocations = counter.count();
  }
  const long rss_end = resident_bytes();
  EXPECT_EQ(failures, 0);
  EXPECT_EQ(allocations, 0) << "heap allocations during " << steps - kWarmup << " steps";
  ASSERT_GT(rss_start, 0);
  const long growth = rss_end - rss_start;
  std::printf(
      "soak: %d steps (%d rollouts), resident %.1f -> %.1f MiB (growth %ld bytes), R = %d\n", steps,
      steps / kRolloutEvery, static_cast<double>(rss_start) / (1 << 20),
      static_cast<double>(rss_end) / (1 << 20), growth, r);
  EXPECT_LT(growth, 1L << 20) << "resident memory grew";

  // The last forecast (of frame `steps`, after observing frames 0 .. steps-1) from a fresh
  // session fed only frames steps-1-R .. steps-1.
  Session fresh(m, {1, 1});
  for (int t = steps - 1 - r; t < steps; ++t) {
    ASSERT_TRUE(fresh.observe(frames[t % 4], poses[t % kLoop]));
  }
  Forecast want(*m, 1, false);
  ASSERT_TRUE(fresh.predict(poses[steps % kLoop], want.buffers()));
  EXPECT_TRUE(one.tokens == want.tokens) << "the long stream's forecast differs";
  EXPECT_TRUE(one.labels == want.labels);
}

}  // namespace
}  // namespace occwm::testing
