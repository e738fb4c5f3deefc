// Many sessions sharing one Model on many threads (issue 13 part 3): each thread runs its own
// scene through observe / predict / rollout / reset; the forecasts must be bit-identical to the
// same sessions run one after another. Through the C++ API and through the C API, for the golden
// small model and a geometry-head model. The tsan preset runs this file under ThreadSanitizer.
#include <gtest/gtest.h>

#include <cstring>
#include <memory>
#include <thread>
#include <vector>

#include "capi/internal.h"
#include "occwm/occwm.h"
#include "test_geo_model.h"
#include "test_session_util.h"

namespace occwm::testing {
namespace {

constexpr int kThreads = 8;
constexpr int kFrames = 5;  // observed per scene before each forecast

// Scene `id`: its own frames (offset into the golden stream) and its own trajectory.
std::vector<std::uint8_t> scene_labels(int id, int t) { return stream_labels(t + id); }
FramePose scene_pose(int id, int t) { return stream_pose(3 * id + t); }

// What one thread does, recorded: tokens and labels of a predict, a 3-step rollout, and a
// predict after reset and a second stream.
struct Record {
  std::vector<std::int32_t> tokens;
  std::vector<std::uint8_t> labels;
  bool operator==(const Record&) const = default;
};

void append(Record& r, const Forecast& f) {
  r.tokens.insert(r.tokens.end(), f.tokens.begin(), f.tokens.end());
  r.labels.insert(r.labels.end(), f.labels.begin(), f.labels.end());
}

Record run_cpp(const std::shared_ptr<const Model>& model, int id) {
  SessionParams params{1 + id % 2, 3};  // 1 or 2 kernel threads of its own
  params.world_model = true;            // the geometry model's tokens are compared too
  Session s(model, params);
  Record r;
  for (int pass = 0; pass < 2; ++pass) {
    for (int t = 0; t < kFrames; ++t) {
      EXPECT_TRUE(s.observe(scene_labels(id, t + pass), scene_pose(id, t + pass)));
    }
    Forecast one(*model, 1, false), three(*model, 3, false);
    EXPECT_TRUE(s.predict(scene_pose(id, kFrames + pass), one.buffers()));
    const std::vector<FramePose> future = {scene_pose(id, kFrames + pass),
                                           scene_pose(id, kFrames + pass + 1),
                                           scene_pose(id, kFrames + pass + 2)};
    EXPECT_TRUE(s.rollout(future, three.buffers()));
    append(r, one);
    append(r, three);
    s.reset();
  }
  return r;
}

occwm_pose c_pose(const FramePose& p) {
  occwm_pose c;
  std::memcpy(c.cam_to_world, p.cam_to_world.data(), sizeof c.cam_to_world);
  std::memcpy(c.grid_to_world, p.grid_to_world.data(), sizeof c.grid_to_world);
  return c;
}

Record run_c(const occwm_model* model, int id) {
  occwm_session_params p;
  occwm_session_params_default(&p);
  p.threads = 1 + id % 2;
  p.max_rollout = 3;
  occwm_session* s = nullptr;
  EXPECT_EQ(occwm_session_create(model, &p, nullptr, 0, &s), OCCWM_OK) << occwm_last_error();
  occwm_model_info info;
  EXPECT_EQ(occwm_model_get_info(model, &info), OCCWM_OK);
  const auto v = static_cast<std::size_t>(info.voxel_count);
  const auto c = static_cast<std::size_t>(info.token_count);
  Record r;
  for (int pass = 0; pass < 2; ++pass) {
    for (int t = 0; t < kFrames; ++t) {
      const auto labels = scene_labels(id, t + pass);
      const occwm_pose pose = c_pose(scene_pose(id, t + pass));
      EXPECT_EQ(occwm_session_observe(s, labels.data(), labels.size(), &pose), OCCWM_OK)
          << occwm_session_last_error(s);
    }
    std::vector<std::int32_t> tokens(4 * c);
    std::vector<std::uint8_t> labels(4 * v);
    occwm_forecast f = {};
    f.tokens = tokens.data();
    f.tokens_size = c;
    f.labels = labels.data();
    f.labels_size = v;
    const occwm_pose next = c_pose(scene_pose(id, kFrames + pass));
    EXPECT_EQ(occwm_session_predict(s, &next, &f), OCCWM_OK) << occwm_session_last_error(s);
    occwm_pose future[3];
    for (int k = 0; k < 3; ++k) future[k] = c_pose(scene_pose(id, kFrames + pass + k));
    f.tokens = tokens.data() + c;
    f.tokens_size = 3 * c;
    f.labels = labels.data() + v;
    f.labels_size = 3 * v;
    EXPECT_EQ(occwm_session_rollout(s, future, 3, &f), OCCWM_OK) << occwm_session_last_error(s);
    r.tokens.insert(r.tokens.end(), tokens.begin(), tokens.end());
    r.labels.insert(r.labels.end(), labels.begin(), labels.end());
    EXPECT_EQ(occwm_session_reset(s), OCCWM_OK);
  }
  occwm_session_free(s);
  return r;
}

template <class Run>
void expect_parallel_equals_serial(Run run) {
  std::vector<Record> serial;
  for (int i = 0; i < kThreads; ++i) serial.push_back(run(i));
  for (int i = 1; i < kThreads; ++i) {
    EXPECT_NE(serial[i].tokens, serial[0].tokens) << "scenes " << i << " and 0 are not distinct";
  }
  std::vector<Record> parallel(kThreads);
  std::vector<std::thread> threads;
  for (int i = 0; i < kThreads; ++i) threads.emplace_back([&, i] { parallel[i] = run(i); });
  for (auto& t : threads) t.join();
  for (int i = 0; i < kThreads; ++i) {
    EXPECT_TRUE(parallel[i] == serial[i]) << "session " << i << " differs from its serial run";
  }
}

TEST(Concurrency, EightCppSessionsShareOneModel) {
  const auto model = small_model();
  expect_parallel_equals_serial([&](int id) { return run_cpp(model, id); });
}

TEST(Concurrency, EightCppSessionsShareOneGeometryModel) {
  const auto model = geo_model(GeoWeights{});
  expect_parallel_equals_serial([&](int id) { return run_cpp(model, id); });
}

TEST(Concurrency, EightCSessionsShareOneModel) {
  occwm_model* m = wrap_model_for_c(small_model());
  ASSERT_NE(m, nullptr);
  expect_parallel_equals_serial([&](int id) { return run_c(m, id); });
  occwm_model_free(m);
}

}  // namespace
}  // namespace occwm::testing
