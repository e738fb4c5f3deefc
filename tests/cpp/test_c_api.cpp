// The C API: handles, caller arena, status codes and messages, no exception crossing.
#include <gtest/gtest.h>

#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "capi/internal.h"
#include "occwm/occwm.h"
#include "test_aligned_model.h"
#include "test_geo_model.h"
#include "test_session_util.h"

extern "C" int occwm_test_c_header_smoke(void);

namespace occwm::testing {
namespace {

occwm_pose c_pose(int t) {
  const FramePose p = stream_pose(t);
  occwm_pose c;
  std::memcpy(c.cam_to_world, p.cam_to_world.data(), sizeof c.cam_to_world);
  std::memcpy(c.grid_to_world, p.grid_to_world.data(), sizeof c.grid_to_world);
  return c;
}

struct CModel {
  occwm_model* m = nullptr;
  CModel() : m(wrap_model_for_c(small_model())) {}
  ~CModel() { occwm_model_free(m); }
};

TEST(CApi, HeaderIsValidC) { EXPECT_EQ(occwm_test_c_header_smoke(), 0); }

TEST(CApi, ModelInfo) {
  CModel cm;
  occwm_model_info info;
  ASSERT_EQ(occwm_model_get_info(cm.m, &info), OCCWM_OK);
  EXPECT_EQ(info.voxel_count, 60 * 60 * 36);
  EXPECT_EQ(info.token_count, 900);
  EXPECT_EQ(info.codebook_size, 512);
  EXPECT_EQ(info.num_classes, 12);
  EXPECT_EQ(info.has_world_model, 1);
  EXPECT_EQ(info.uses_pose, 1);
  EXPECT_EQ(info.history_window, 16);
  EXPECT_EQ(occwm_model_get_info(nullptr, &info), OCCWM_INVALID_ARGUMENT);
  EXPECT_NE(std::string(occwm_last_error()).find("model"), std::string::npos);
}

TEST(CApi, HeadKindNamesWhatDecodesTheForecast) {
  const auto kind = [](const std::shared_ptr<const Model>& model) {
    occwm_model* m = wrap_model_for_c(model);
    int32_t k = -1;
    EXPECT_EQ(occwm_model_head_kind(m, &k), OCCWM_OK);
    EXPECT_EQ(occwm_model_head_kind(m, nullptr), OCCWM_INVALID_ARGUMENT);
    occwm_model_free(m);
    return k;
  };
  EXPECT_EQ(kind(small_model()), OCCWM_HEAD_TOKENS);
  EXPECT_EQ(kind(geo_model()), OCCWM_HEAD_GEOMETRY);
  EXPECT_EQ(kind(aligned_model()), OCCWM_HEAD_ALIGNED);
  EXPECT_EQ(aligned_model()->head_kind(), HeadKind::kAligned);
  int32_t k = -1;
  EXPECT_EQ(occwm_model_head_kind(nullptr, &k), OCCWM_INVALID_ARGUMENT);
  EXPECT_EQ(k, -1);
}

TEST(CApi, StreamWithCallerArenaMatchesTheCppApi) {
  CModel cm;
  occwm_session_params p;
  occwm_session_params_default(&p);
  p.max_rollout = 3;
  size_t bytes = 0;
  ASSERT_EQ(occwm_session_arena_size(cm.m, &p, &bytes), OCCWM_OK);
  EXPECT_EQ(bytes, Session::arena_bytes(*small_model(), {1, 3}));
  void* arena = std::aligned_alloc(64, (bytes + 63) / 64 * 64);
  occwm_session* s = nullptr;
  ASSERT_EQ(occwm_session_create(cm.m, &p, arena, bytes, &s), OCCWM_OK) << occwm_last_error();
  Session cpp(small_model(), {1, 3});
  for (int t = 0; t < 3; ++t) {
    const auto labels = stream_labels(t);
    const occwm_pose pose = c_pose(t);
    ASSERT_EQ(occwm_session_observe(s, labels.data(), labels.size(), &pose), OCCWM_OK);
    ASSERT_TRUE(cpp.observe(labels, stream_pose(t)));
  }
  int32_t frames = 0;
  ASSERT_EQ(occwm_session_frames_observed(s, &frames), OCCWM_OK);
  EXPECT_EQ(frames, 3);
  Forecast a(*small_model(), 2, false), b(*small_model(), 2, false);
  occwm_forecast f = {};
  f.labels = a.labels.data();
  f.labels_size = a.labels.size();
  f.tokens = a.tokens.data();
  f.tokens_size = a.tokens.size();
  const occwm_pose future[2] = {c_pose(3), c_pose(4)};
  ASSERT_EQ(occwm_session_rollout(s, future, 2, &f), OCCWM_OK) << occwm_session_last_error(s);
  const std::vector<FramePose> cpp_future = {stream_pose(3), stream_pose(4)};
  ASSERT_TRUE(cpp.rollout(cpp_future, {b.labels, {}, b.tokens, {}}));
  EXPECT_EQ(a.labels, b.labels);
  EXPECT_EQ(a.tokens, b.tokens);
  // predict == the first rollout step
  std::vector<uint8_t> one(60 * 60 * 36);
  occwm_forecast g = {};
  g.labels = one.data();
  g.labels_size = one.size();
  ASSERT_EQ(occwm_session_predict(s, &future[0], &g), OCCWM_OK);
  EXPECT_TRUE(std::equal(one.begin(), one.end(), a.labels.begin()));
  ASSERT_EQ(occwm_session_reset(s), OCCWM_OK);
  ASSERT_EQ(occwm_session_frames_observed(s, &frames), OCCWM_OK);
  EXPECT_EQ(frames, 0);
  occwm_session_free(s);
  std::free(arena);
}

// The tokenizer through the C API: the C++ session's encode / decode, its refusals as statuses.
TEST(CApi, EncodeDecodeMatchTheCppSession) {
  CModel cm;
  occwm_session* s = nullptr;
  ASSERT_EQ(occwm_session_create(cm.m, nullptr, nullptr, 0, &s), OCCWM_OK) << occwm_last_error();
  Session cpp(small_model());
  const auto labels = stream_labels(2);
  std::vector<int32_t> tokens(900, -1), want(900, -2);
  ASSERT_EQ(occwm_session_encode(s, labels.data(), labels.size(), tokens.data(), tokens.size()),
            OCCWM_OK)
      << occwm_session_last_error(s);
  ASSERT_TRUE(cpp.encode(labels, want));
  EXPECT_EQ(tokens, want);
  const std::size_t v = labels.size(), k = static_cast<std::size_t>(small_model()->num_classes());
  std::vector<uint8_t> got(v, 255), ref(v, 254);
  std::vector<float> probs(v * k, -1.0f), ref_probs(v * k, -2.0f);
  ASSERT_EQ(occwm_session_decode(s, tokens.data(), tokens.size(), got.data(), got.size(),
                                 probs.data(), probs.size()),
            OCCWM_OK);
  ASSERT_TRUE(cpp.decode(tokens, ref, ref_probs));
  EXPECT_EQ(got, ref);
  EXPECT_EQ(probs, ref_probs);
  std::vector<uint8_t> only(v, 255);  // labels only
  ASSERT_EQ(
      occwm_session_decode(s, tokens.data(), tokens.size(), only.data(), only.size(), nullptr, 0),
      OCCWM_OK);
  EXPECT_EQ(only, ref);
  // Refusals: a short buffer, NULL pointers, a code out of range; the session still streams.
  EXPECT_EQ(occwm_session_encode(s, labels.data(), labels.size(), tokens.data(), 899),
            OCCWM_INVALID_ARGUMENT);
  EXPECT_NE(std::string(occwm_session_last_error(s)).find("tokens"), std::string::npos);
  EXPECT_EQ(occwm_session_encode(s, nullptr, 0, tokens.data(), tokens.size()),
            OCCWM_INVALID_ARGUMENT);
  EXPECT_EQ(
      occwm_session_decode(s, tokens.data(), tokens.size(), got.data(), got.size(), nullptr, 5),
      OCCWM_INVALID_ARGUMENT);
  std::vector<int32_t> bad = tokens;
  bad[7] = 1 << 20;
  EXPECT_NE(occwm_session_decode(s, bad.data(), bad.size(), got.data(), got.size(), nullptr, 0),
            OCCWM_OK);
  const occwm_pose pose = c_pose(0);
  EXPECT_EQ(occwm_session_observe(s, labels.data(), labels.size(), &pose), OCCWM_OK);
  occwm_session_free(s);
  // A model without a tokenizer refuses both.
  occwm_model* am = wrap_model_for_c(aligned_model());
  occwm_session* as = nullptr;
  ASSERT_EQ(occwm_session_create(am, nullptr, nullptr, 0, &as), OCCWM_OK) << occwm_last_error();
  EXPECT_EQ(occwm_session_encode(as, labels.data(), labels.size(), tokens.data(), tokens.size()),
            OCCWM_UNSUPPORTED);
  EXPECT_NE(std::string(occwm_session_last_error(as)).find("tokenizer"), std::string::npos);
  EXPECT_EQ(
      occwm_session_decode(as, tokens.data(), tokens.size(), got.data(), got.size(), nullptr, 0),
      OCCWM_UNSUPPORTED);
  occwm_session_free(as);
  occwm_model_free(am);
}

TEST(CApi, ErrorsAreStatusesWithMessages) {
  CModel cm;
  occwm_session* s = nullptr;
  ASSERT_EQ(occwm_session_create(cm.m, nullptr, nullptr, 0, &s), OCCWM_OK);
  std::vector<uint8_t> labels = stream_labels(0);
  const occwm_pose pose = c_pose(0);
  occwm_forecast f = {};
  // predict before observe
  EXPECT_EQ(occwm_session_predict(s, &pose, &f), OCCWM_FAILED_PRECONDITION);
  EXPECT_NE(std::string(occwm_session_last_error(s)).find("observe"), std::string::npos);
  // bad label, bad size, bad pose, NULLs
  labels[10] = 77;
  EXPECT_EQ(occwm_session_observe(s, labels.data(), labels.size(), &pose), OCCWM_INVALID_ARGUMENT);
  EXPECT_NE(std::string(occwm_session_last_error(s)).find("voxel 10 is 77"), std::string::npos);
  labels[10] = 0;
  EXPECT_EQ(occwm_session_observe(s, labels.data(), labels.size() - 1, &pose),
            OCCWM_INVALID_ARGUMENT);
  occwm_pose bad = pose;
  bad.grid_to_world[0] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(occwm_session_observe(s, labels.data(), labels.size(), &bad), OCCWM_INVALID_ARGUMENT);
  EXPECT_EQ(occwm_session_observe(s, nullptr, 0, &pose), OCCWM_INVALID_ARGUMENT);
  EXPECT_EQ(occwm_session_observe(s, labels.data(), labels.size(), nullptr),
            OCCWM_INVALID_ARGUMENT);
  int32_t frames = -1;
  ASSERT_EQ(occwm_session_frames_observed(s, &frames), OCCWM_OK);
  EXPECT_EQ(frames, 0);
  ASSERT_EQ(occwm_session_observe(s, labels.data(), labels.size(), &pose), OCCWM_OK);
  f.labels = nullptr;
  f.labels_size = 5;
  EXPECT_EQ(occwm_session_predict(s, &pose, &f), OCCWM_INVALID_ARGUMENT);
  EXPECT_EQ(occwm_session_rollout(s, nullptr, 2, nullptr), OCCWM_INVALID_ARGUMENT);
  std::vector<occwm_pose> many(65, pose);
  EXPECT_EQ(occwm_session_rollout(s, many.data(), many.size(), nullptr), OCCWM_OUT_OF_RANGE);
  occwm_session_free(s);
  occwm_session_free(nullptr);
  occwm_model_free(nullptr);
}

TEST(CApi, ObserveForecastFeedsAGeometryHeadLikeTheCppApi) {
  const auto m = geo_model();
  occwm_model* cm = wrap_model_for_c(m);
  occwm_session* s = nullptr;
  occwm_session_params params;
  occwm_session_params_default(&params);
  params.world_model = OCCWM_WORLD_MODEL_ON;  // its tokens are fed back below
  ASSERT_EQ(occwm_session_create(cm, &params, nullptr, 0, &s), OCCWM_OK);
  Session cpp(m, with_world());
  const auto labels = stream_labels(0);
  const occwm_pose p0 = c_pose(0), p1 = c_pose(1), p2 = c_pose(2);
  ASSERT_EQ(occwm_session_observe(s, labels.data(), labels.size(), &p0), OCCWM_OK);
  ASSERT_TRUE(cpp.observe(labels, stream_pose(0)));
  Forecast a(*m, 1, false), b(*m, 1, false);
  ASSERT_TRUE(cpp.predict(stream_pose(1), a.buffers()));
  EXPECT_EQ(occwm_session_observe_forecast(s, a.tokens.data(), a.tokens.size(), nullptr, 5, &p1),
            OCCWM_INVALID_ARGUMENT);
  EXPECT_EQ(
      occwm_session_observe_forecast(s, a.tokens.data(), a.tokens.size(), a.labels.data(), 10, &p1),
      OCCWM_INVALID_ARGUMENT);
  ASSERT_EQ(occwm_session_observe_forecast(s, a.tokens.data(), a.tokens.size(), a.labels.data(),
                                           a.labels.size(), &p1),
            OCCWM_OK);
  ASSERT_TRUE(cpp.observe_forecast(a.tokens, a.labels, stream_pose(1)));
  std::vector<uint8_t> c_labels(a.labels.size());
  occwm_forecast f = {};
  f.labels = c_labels.data();
  f.labels_size = c_labels.size();
  ASSERT_EQ(occwm_session_predict(s, &p2, &f), OCCWM_OK);
  ASSERT_TRUE(cpp.predict(stream_pose(2), b.buffers()));
  EXPECT_EQ(c_labels, b.labels);
  occwm_session_free(s);
  occwm_model_free(cm);
}

TEST(CApi, CreationFailuresNeverThrow) {
  CModel cm;
  occwm_session* s = reinterpret_cast<occwm_session*>(0x1);
  occwm_session_params p;
  occwm_session_params_default(&p);
  p.threads = 0;
  EXPECT_EQ(occwm_session_create(cm.m, &p, nullptr, 0, &s), OCCWM_INVALID_ARGUMENT);
  EXPECT_EQ(s, nullptr);
  EXPECT_NE(std::string(occwm_last_error()).find("threads"), std::string::npos);
  occwm_session_params_default(&p);
  p.struct_size = 4;
  EXPECT_EQ(occwm_session_create(cm.m, &p, nullptr, 0, &s), OCCWM_INVALID_ARGUMENT);
  occwm_session_params_default(&p);
  alignas(64) static unsigned char tiny[1024];
  EXPECT_EQ(occwm_session_create(cm.m, &p, tiny, sizeof tiny, &s), OCCWM_INVALID_ARGUMENT);
  EXPECT_NE(std::string(occwm_last_error()).find("arena"), std::string::npos);
  EXPECT_EQ(occwm_session_create(cm.m, &p, nullptr, 16, &s), OCCWM_INVALID_ARGUMENT);
  occwm_model* m = reinterpret_cast<occwm_model*>(0x1);
  EXPECT_NE(occwm_model_load("/nonexistent/model.occwm", &m), OCCWM_OK);
  EXPECT_EQ(m, nullptr);
  EXPECT_STRNE(occwm_last_error(), "");
  const unsigned char junk[64] = {1, 2, 3};
  EXPECT_NE(occwm_model_load_from_memory(junk, sizeof junk, &m), OCCWM_OK);
  EXPECT_EQ(m, nullptr);
  EXPECT_STREQ(occwm_status_name(OCCWM_FORMAT_ERROR), "format error");
}

TEST(CApi, PrecisionParamAndShorterParamsOfOlderCallers) {
  CModel cm;
  occwm_session_params p;
  occwm_session_params_default(&p);
  EXPECT_EQ(p.precision, OCCWM_PRECISION_AUTO);
  occwm_session* s = nullptr;
  p.precision = OCCWM_PRECISION_BF16;
  ASSERT_EQ(occwm_session_create(cm.m, &p, nullptr, 0, &s), OCCWM_OK) << occwm_last_error();
  occwm_session_free(s);
  p.precision = 9;
  EXPECT_EQ(occwm_session_create(cm.m, &p, nullptr, 0, &s), OCCWM_INVALID_ARGUMENT);
  EXPECT_NE(std::string(occwm_last_error()).find("precision"), std::string::npos);
  // A caller built before `precision` existed passes the struct without it: accepted, auto.
  p.struct_size = static_cast<uint32_t>(offsetof(occwm_session_params, precision));
  ASSERT_EQ(occwm_session_create(cm.m, &p, nullptr, 0, &s), OCCWM_OK) << occwm_last_error();
  occwm_session_free(s);
  // skip_world_model: this model forecasts through its world model, so 1 is refused; a caller
  // built before the field existed (struct up to `precision`) gets the world model.
  occwm_session_params_default(&p);
  EXPECT_EQ(p.skip_world_model, 0);
  EXPECT_EQ(p.world_model, OCCWM_WORLD_MODEL_AUTO);
  p.skip_world_model = 1;
  EXPECT_EQ(occwm_session_create(cm.m, &p, nullptr, 0, &s), OCCWM_INVALID_ARGUMENT);
  EXPECT_NE(std::string(occwm_last_error()).find("world_model"), std::string::npos);
  p.struct_size = static_cast<uint32_t>(offsetof(occwm_session_params, skip_world_model));
  ASSERT_EQ(occwm_session_create(cm.m, &p, nullptr, 0, &s), OCCWM_OK) << occwm_last_error();
  occwm_session_free(s);
  p.precision = 9;  // that struct's precision is still read
  EXPECT_EQ(occwm_session_create(cm.m, &p, nullptr, 0, &s), OCCWM_INVALID_ARGUMENT);
}

// params.world_model: AUTO lets the model decide (a warp-only geometry head: off; the paper's
// model: on), ON / OFF as told, other values refused by name; skip_world_model = 1 still means
// off, and a struct that ends before world_model keeps its skip_world_model = 0 meaning (on).
TEST(CApi, WorldModelSettingAndTheModelsDefault) {
  occwm_model* geo = wrap_model_for_c(geo_model(history_head(4)));
  CModel small;
  auto runs = [](occwm_model* m, const occwm_session_params& p) {
    occwm_session* s = nullptr;
    const occwm_status st = occwm_session_create(m, &p, nullptr, 0, &s);
    if (st != OCCWM_OK) return -static_cast<int>(st);
    int32_t r = -1;
    EXPECT_EQ(occwm_session_runs_world_model(s, &r), OCCWM_OK);
    occwm_session_free(s);
    return static_cast<int>(r);
  };
  occwm_session_params p;
  occwm_session_params_default(&p);
  EXPECT_EQ(runs(geo, p), 0);
  EXPECT_EQ(runs(small.m, p), 1);
  p.world_model = OCCWM_WORLD_MODEL_ON;
  EXPECT_EQ(runs(geo, p), 1);
  p.world_model = OCCWM_WORLD_MODEL_OFF;
  EXPECT_EQ(runs(geo, p), 0);
  EXPECT_EQ(runs(small.m, p), -OCCWM_INVALID_ARGUMENT);
  p.world_model = 7;
  EXPECT_EQ(runs(geo, p), -OCCWM_INVALID_ARGUMENT);
  EXPECT_NE(std::string(occwm_last_error()).find("params.world_model"), std::string::npos);
  p.world_model = OCCWM_WORLD_MODEL_AUTO;
  p.skip_world_model = 1;
  EXPECT_EQ(runs(geo, p), 0);
  p.skip_world_model = 0;
  p.struct_size = static_cast<uint32_t>(offsetof(occwm_session_params, world_model));
  EXPECT_EQ(runs(geo, p), 1);
  p.struct_size = static_cast<uint32_t>(offsetof(occwm_session_params, skip_world_model));
  EXPECT_EQ(runs(geo, p), 0);
  int32_t r = 0;
  EXPECT_EQ(occwm_session_runs_world_model(nullptr, &r), OCCWM_INVALID_ARGUMENT);
  occwm_model_free(geo);
}

#if defined(OCCWM_TEST_MODELS_DIR)
// The perception-fault policies through the C struct (and its default for older callers), the
// outcome of each observe and the counters.
TEST(CApi, PerceptionFaultPoliciesOutcomesAndCounters) {
  CModel cm;
  occwm_session_params p;
  occwm_session_params_default(&p);
  EXPECT_EQ(p.pose_jump, OCCWM_POSE_JUMP_RESET);
  EXPECT_EQ(p.unknown_frame, OCCWM_UNKNOWN_FRAME_SKIP);
  EXPECT_EQ(p.pose_jump_translation_m, 1.0);
  EXPECT_EQ(p.pose_jump_rotation_deg, 60.0);
  p.pose_jump = OCCWM_POSE_JUMP_REFUSE;
  occwm_session* s = nullptr;
  ASSERT_EQ(occwm_session_create(cm.m, &p, nullptr, 0, &s), OCCWM_OK) << occwm_last_error();
  int32_t outcome = -1;
  ASSERT_EQ(occwm_session_last_observe(s, &outcome), OCCWM_OK);
  EXPECT_EQ(outcome, OCCWM_OBSERVE_NONE);
  const auto labels = stream_labels(0);
  occwm_pose pose = c_pose(0);
  ASSERT_EQ(occwm_session_observe(s, labels.data(), labels.size(), &pose), OCCWM_OK);
  pose.cam_to_world[3] += 5.0;
  pose.grid_to_world[3] += 5.0;
  EXPECT_EQ(occwm_session_observe(s, labels.data(), labels.size(), &pose),
            OCCWM_FAILED_PRECONDITION);
  EXPECT_NE(std::string(occwm_session_last_error(s)).find("relocalisation"), std::string::npos);
  const std::vector<std::uint8_t> unknown(labels.size(), 255);
  ASSERT_EQ(occwm_session_observe(s, unknown.data(), unknown.size(), &pose), OCCWM_OK);
  ASSERT_EQ(occwm_session_last_observe(s, &outcome), OCCWM_OK);
  EXPECT_EQ(outcome, OCCWM_OBSERVE_SKIPPED_UNKNOWN);
  occwm_faults f;
  ASSERT_EQ(occwm_session_faults(s, &f), OCCWM_OK);
  EXPECT_EQ(f.pose_jumps_refused, 1);
  EXPECT_EQ(f.unknown_frames_skipped, 1);
  EXPECT_EQ(f.pose_jump_resets, 0);
  occwm_session_free(s);
  // A struct of an older caller (up to world_model) gets the default policy: reset.
  occwm_session_params_default(&p);
  p.pose_jump = OCCWM_POSE_JUMP_REFUSE;
  p.struct_size = static_cast<uint32_t>(offsetof(occwm_session_params, pose_jump));
  ASSERT_EQ(occwm_session_create(cm.m, &p, nullptr, 0, &s), OCCWM_OK) << occwm_last_error();
  pose = c_pose(0);
  ASSERT_EQ(occwm_session_observe(s, labels.data(), labels.size(), &pose), OCCWM_OK);
  pose.cam_to_world[3] += 5.0;
  pose.grid_to_world[3] += 5.0;
  ASSERT_EQ(occwm_session_observe(s, labels.data(), labels.size(), &pose), OCCWM_OK);
  ASSERT_EQ(occwm_session_last_observe(s, &outcome), OCCWM_OK);
  EXPECT_EQ(outcome, OCCWM_OBSERVE_RESET_BY_POSE_JUMP);
  occwm_session_free(s);
  occwm_session_params_default(&p);
  p.pose_jump = 5;
  EXPECT_EQ(occwm_session_create(cm.m, &p, nullptr, 0, &s), OCCWM_INVALID_ARGUMENT);
  EXPECT_NE(std::string(occwm_last_error()).find("pose_jump"), std::string::npos);
}

TEST(CApi, SnapshotsRestoreBitForBitAndRefusalsCarryAMessage) {
  CModel cm;
  occwm_session *a = nullptr, *b = nullptr;
  ASSERT_EQ(occwm_session_create(cm.m, nullptr, nullptr, 0, &a), OCCWM_OK);
  ASSERT_EQ(occwm_session_create(cm.m, nullptr, nullptr, 0, &b), OCCWM_OK);
  for (int t = 0; t < 3; ++t) {
    const auto labels = stream_labels(t);
    const occwm_pose pose = c_pose(t);
    ASSERT_EQ(occwm_session_observe(a, labels.data(), labels.size(), &pose), OCCWM_OK);
  }
  size_t size = 0;
  ASSERT_EQ(occwm_session_save_snapshot_to_memory(a, nullptr, 0, &size), OCCWM_OK);
  ASSERT_GT(size, 16u);
  std::vector<std::uint8_t> bytes(size);
  EXPECT_EQ(occwm_session_save_snapshot_to_memory(a, bytes.data(), size - 1, &size),
            OCCWM_OUT_OF_RANGE);
  EXPECT_NE(std::string(occwm_session_last_error(a)).find("do not fit"), std::string::npos);
  ASSERT_EQ(occwm_session_save_snapshot_to_memory(a, bytes.data(), bytes.size(), &size), OCCWM_OK);
  // A damaged copy is refused with a message and b stays empty.
  std::vector<std::uint8_t> damaged = bytes;
  damaged[damaged.size() / 3] ^= 1;
  EXPECT_EQ(occwm_session_restore_snapshot_from_memory(b, damaged.data(), damaged.size()),
            OCCWM_FORMAT_ERROR);
  EXPECT_NE(std::string(occwm_session_last_error(b)).find("checksum mismatch"), std::string::npos);
  int32_t frames = -1;
  ASSERT_EQ(occwm_session_frames_observed(b, &frames), OCCWM_OK);
  EXPECT_EQ(frames, 0);
  ASSERT_EQ(occwm_session_restore_snapshot_from_memory(b, bytes.data(), bytes.size()), OCCWM_OK)
      << occwm_session_last_error(b);
  const auto path = std::filesystem::temp_directory_path() / "occwm-c-api-snapshot.occsnap";
  ASSERT_EQ(occwm_session_save_snapshot(a, path.c_str()), OCCWM_OK) << occwm_session_last_error(a);
  occwm_session* c = nullptr;
  ASSERT_EQ(occwm_session_create(cm.m, nullptr, nullptr, 0, &c), OCCWM_OK);
  ASSERT_EQ(occwm_session_restore_snapshot(c, path.c_str()), OCCWM_OK)
      << occwm_session_last_error(c);
  std::filesystem::remove(path);
  EXPECT_EQ(occwm_session_restore_snapshot(c, path.c_str()), OCCWM_IO_ERROR);
  EXPECT_EQ(occwm_session_restore_snapshot(c, nullptr), OCCWM_INVALID_ARGUMENT);
  // The three forecast alike.
  std::vector<std::uint8_t> la(60 * 60 * 36), lb(la.size()), lc(la.size());
  const occwm_pose next = c_pose(3);
  for (auto [s, l] : {std::pair{a, &la}, std::pair{b, &lb}, std::pair{c, &lc}}) {
    occwm_forecast f = {};
    f.labels = l->data();
    f.labels_size = l->size();
    ASSERT_EQ(occwm_session_predict(s, &next, &f), OCCWM_OK) << occwm_session_last_error(s);
  }
  EXPECT_EQ(la, lb);
  EXPECT_EQ(la, lc);
  occwm_session_free(a);
  occwm_session_free(b);
  occwm_session_free(c);
}

TEST(CApi, LoadsConvertedModelFiles) {
  const std::filesystem::path file =
      std::filesystem::path(OCCWM_TEST_MODELS_DIR) / "small-roboocc.occwm";
  if (!std::filesystem::exists(file)) GTEST_SKIP() << "no " << file;
  occwm_model* m = nullptr;
  ASSERT_EQ(occwm_model_load(file.c_str(), &m), OCCWM_OK) << occwm_last_error();
  std::ifstream in(file, std::ios::binary);
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  occwm_model* m2 = nullptr;
  ASSERT_EQ(occwm_model_load_from_memory(bytes.data(), bytes.size(), &m2), OCCWM_OK);
  // both give the in-memory golden model's forecast
  occwm_session *s = nullptr, *s2 = nullptr;
  ASSERT_EQ(occwm_session_create(m, nullptr, nullptr, 0, &s), OCCWM_OK);
  ASSERT_EQ(occwm_session_create(m2, nullptr, nullptr, 0, &s2), OCCWM_OK);
  occwm_model_free(m);  // the sessions keep the model alive
  occwm_model_free(m2);
  Session ref(small_model());
  std::vector<int32_t> ta(900), tb(900);
  for (int t = 0; t < 2; ++t) {
    const auto labels = stream_labels(t);
    const occwm_pose pose = c_pose(t);
    ASSERT_EQ(occwm_session_observe(s, labels.data(), labels.size(), &pose), OCCWM_OK);
    ASSERT_EQ(occwm_session_observe(s2, labels.data(), labels.size(), &pose), OCCWM_OK);
    ASSERT_TRUE(ref.observe(labels, stream_pose(t)));
  }
  occwm_forecast f = {};
  f.tokens = ta.data();
  f.tokens_size = ta.size();
  const occwm_pose next = c_pose(2);
  ASSERT_EQ(occwm_session_predict(s, &next, &f), OCCWM_OK);
  f.tokens = tb.data();
  ASSERT_EQ(occwm_session_predict(s2, &next, &f), OCCWM_OK);
  std::vector<int32_t> want(900);
  ASSERT_TRUE(ref.predict(stream_pose(2), {{}, {}, want, {}}));
  EXPECT_EQ(ta, want);
  EXPECT_EQ(tb, want);
  occwm_session_free(s);
  occwm_session_free(s2);
}

// OCCWM_LOAD_COPY: the model keeps its own bytes, so rewriting the file in place and then
// truncating it (what would change weights under, or fault, a mapped model) changes nothing.
TEST(CApi, CopyLoadSurvivesTheFileBeingRewrittenAndTruncated) {
  const std::filesystem::path src =
      std::filesystem::path(OCCWM_TEST_MODELS_DIR) / "small-roboocc.occwm";
  if (!std::filesystem::exists(src)) GTEST_SKIP() << "no " << src;
  const std::filesystem::path file =
      std::filesystem::path(::testing::TempDir()) / "occwm-copy-load.occwm";
  std::filesystem::copy_file(src, file, std::filesystem::copy_options::overwrite_existing);
  occwm_model* m = nullptr;
  ASSERT_EQ(occwm_model_load_ex(file.c_str(), 0x80u, &m), OCCWM_INVALID_ARGUMENT);
  EXPECT_NE(std::string(occwm_last_error()).find("unknown flags 0x80"), std::string::npos);
  EXPECT_EQ(m, nullptr);
  ASSERT_EQ(occwm_model_load_ex(file.c_str(), OCCWM_LOAD_COPY, &m), OCCWM_OK) << occwm_last_error();
  occwm_session* s = nullptr;
  ASSERT_EQ(occwm_session_create(m, nullptr, nullptr, 0, &s), OCCWM_OK);
  occwm_model_free(m);
  auto forecast = [&] {
    occwm_session_reset(s);
    for (int t = 0; t < 2; ++t) {
      const auto labels = stream_labels(t);
      const occwm_pose pose = c_pose(t);
      EXPECT_EQ(occwm_session_observe(s, labels.data(), labels.size(), &pose), OCCWM_OK);
    }
    std::vector<int32_t> tokens(900);
    occwm_forecast f = {};
    f.tokens = tokens.data();
    f.tokens_size = tokens.size();
    const occwm_pose next = c_pose(2);
    EXPECT_EQ(occwm_session_predict(s, &next, &f), OCCWM_OK) << occwm_last_error();
    return tokens;
  };
  const auto before = forecast();
  {  // rewrite every byte in place (same inode), then cut the file to a few bytes
    const auto size = std::filesystem::file_size(file);
    std::fstream io(file, std::ios::in | std::ios::out | std::ios::binary);
    const std::vector<char> junk(size, '\x5a');
    io.write(junk.data(), static_cast<std::streamsize>(junk.size()));
  }
  EXPECT_EQ(forecast(), before);
  std::filesystem::resize_file(file, 16);
  EXPECT_EQ(forecast(), before);
  Session ref(small_model());
  std::vector<int32_t> want(900);
  for (int t = 0; t < 2; ++t) ASSERT_TRUE(ref.observe(stream_labels(t), stream_pose(t)));
  ASSERT_TRUE(ref.predict(stream_pose(2), {{}, {}, want, {}}));
  EXPECT_EQ(before, want);
  occwm_session_free(s);
  std::filesystem::remove(file);
}
#endif

}  // namespace
}  // namespace occwm::testing
