#include <gtest/gtest.h>

#include <cmath>
#include <cstddef>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <vector>

#include "occwm/error.h"
#include "occwm/eval/baselines.h"
#include "occwm/eval/history_vote.h"
#include "occwm/eval/model_forecaster.h"
#include "occwm/eval/motion.h"
#include "occwm/eval/protocol.h"
#include "occwm/eval/report.h"
#include "occwm/model.h"
#include "test_eval_helpers.h"

namespace occwm {
namespace {

namespace fs = std::filesystem;
using eval::EvalResult;
using eval::Region;
using eval::Task;
using testing::kFast;

// Records every call; its forecast is a constant class that changes with each call, so fed-back
// observations can be told apart from ground truth.
class RecordingForecaster final : public eval::Forecaster {
 public:
  struct Obs {
    std::uint32_t index;
    bool predicted;
    std::vector<std::uint8_t> labels;
    Mat4 grid_to_world;
  };
  std::vector<Mat4> forecast_grid;
  std::vector<Obs> observed;
  std::vector<std::uint32_t> forecast_for;
  std::vector<std::vector<std::uint8_t>> outputs;
  int resets = 0;

  [[nodiscard]] std::string name() const override { return "recorder"; }
  void reset(const GridSpec&) override {
    ++resets;
    observed.clear();
  }
  void observe(const eval::Observation& o) override {
    observed.push_back(
        {o.pose.index, o.predicted, {o.labels.begin(), o.labels.end()}, o.pose.grid_to_world});
  }
  void forecast(const eval::Pose& next, std::span<std::uint8_t> out) override {
    forecast_for.push_back(next.index);
    forecast_grid.push_back(next.grid_to_world);
    const auto v = static_cast<std::uint8_t>(1 + forecast_for.size() % 11);
    std::fill(out.begin(), out.end(), v);
    outputs.emplace_back(out.begin(), out.end());
  }
};

TEST(EvalProtocol, NextStateIsSixteenTeacherForcedForecasts) {
  const Sequence seq = testing::make_room_sequence(20);
  RecordingForecaster f;
  EvalResult r;
  eval::evaluate_sequence(f, seq, eval::protocol_spec(Task::Next), Region::Whole, "room", r);
  EXPECT_EQ(r.frames_evaluated, 16u);
  EXPECT_EQ(r.scenes, 1u);
  EXPECT_EQ(r.steps.size(), 16u);
  EXPECT_EQ(f.resets, 1);
  ASSERT_EQ(f.forecast_for.size(), 16u);
  ASSERT_EQ(f.observed.size(), 16u);  // GT frames 0..15
  for (std::uint32_t t = 0; t < 16; ++t) {
    EXPECT_EQ(f.forecast_for[t], t + 1);
    EXPECT_EQ(f.observed[t].index, t);
    EXPECT_FALSE(f.observed[t].predicted);
    EXPECT_EQ(f.observed[t].labels, seq.frames[t].labels);  // ground truth, not the forecast
  }
  // Frames 17.. are never used; every known voxel of frames 1..16 is counted once.
  std::uint64_t known = 0;
  for (std::size_t t = 1; t <= 16; ++t) {
    for (auto v : seq.frames[t].labels) known += v != kUnknown;
  }
  EXPECT_EQ(r.pooled.total(), known);
}

// Sequence format 1.2: a method is fed what the robot observed (labels and believed poses, also
// the believed pose of the frame it forecasts); the forecast is scored against the ground truth.
Sequence with_observation_channel(Sequence seq) {
  for (Frame& f : seq.frames) {
    f.observed = f.labels;
    for (std::size_t i = 0; i < f.observed.size(); i += 7) f.observed[i] = kUnknown;
    Mat4 g = f.grid_to_world;
    g[3] += 0.02f;
    Mat4 c = f.cam_to_world;
    c[3] += 0.02f;
    f.observed_grid_to_world = g;
    f.observed_cam_to_world = c;
  }
  return seq;
}

TEST(EvalProtocol, MethodsAreFedTheObservationChannelAndScoredOnTheTruth) {
  const Sequence seq = with_observation_channel(testing::make_room_sequence(20));
  RecordingForecaster f;
  EvalResult r;
  eval::evaluate_sequence(f, seq, eval::protocol_spec(Task::Next), Region::Whole, "room", r);
  ASSERT_EQ(f.observed.size(), 16u);
  for (std::uint32_t t = 0; t < 16; ++t) {
    EXPECT_EQ(f.observed[t].labels, seq.frames[t].observed);
    EXPECT_EQ(f.observed[t].grid_to_world, *seq.frames[t].observed_grid_to_world);
    EXPECT_EQ(f.forecast_grid[t], *seq.frames[t + 1].observed_grid_to_world);
  }
  // Scored against the ground truth: the same counts as without the channel.
  RecordingForecaster g;
  EvalResult plain;
  eval::evaluate_sequence(g, testing::make_room_sequence(20), eval::protocol_spec(Task::Next),
                          Region::Whole, "room", plain);
  EXPECT_EQ(r.pooled, plain.pooled);
}

TEST(EvalProtocol, UnseenRegionCountsOnlyWhatNoHistoryFrameKnows) {
  Sequence seq = testing::make_room_sequence(20);
  eval::ProtocolSpec spec = eval::protocol_spec(Task::Next);
  RecordingForecaster f;
  EvalResult whole, unseen;
  eval::evaluate_sequence(f, seq, spec, Region::Whole, "room", whole);
  eval::evaluate_sequence(f, seq, spec, Region::Unseen, "room", unseen);
  EXPECT_EQ(unseen.region, "unseen");
  EXPECT_GT(unseen.pooled.total(), 0u);
  EXPECT_LT(unseen.pooled.total(), whole.pooled.total() / 2);
  // A history that observed nothing leaves every target voxel unseen.
  for (Frame& fr : seq.frames) fr.observed.assign(fr.labels.size(), kUnknown);
  EvalResult blind;
  eval::evaluate_sequence(f, seq, spec, Region::Unseen, "room", blind);
  EXPECT_EQ(blind.pooled.total(), whole.pooled.total());
  // The mask itself: a frame warped onto itself leaves exactly its unknown voxels unseen.
  const Frame& a = seq.frames[3];
  const std::vector<std::uint8_t> truth = testing::make_room_sequence(20).frames[3].labels;
  std::vector<std::uint8_t> mask(truth.size());
  const std::span<const std::uint8_t> hist[] = {truth};
  const Mat4 poses[] = {a.grid_to_world};
  eval::unseen_mask(seq.grid, hist, poses, a.grid_to_world, mask);
  for (std::size_t v = 0; v < mask.size(); ++v) ASSERT_EQ(mask[v], truth[v] == kUnknown ? 1 : 0);
}

TEST(EvalProtocol, RegionNames) {
  EXPECT_EQ(eval::parse_region("unseen"), Region::Unseen);
  EXPECT_EQ(eval::parse_region("dynamic"), Region::Dynamic);
  EXPECT_EQ(eval::region_name(Region::Dynamic), "dynamic");
  EXPECT_THROW((void)eval::parse_region("flying"), std::invalid_argument);
}

// The history-vote baseline is the rule of roboocc-geo-small: the same labels, next-state and
// in a rollout (where neither feeds forecasts back into the vote).
TEST(HistoryVote, EqualsTheGeometryModelsForecasts) {
  const auto model = Model::load(OCCWM_GEO_MODEL);
  for (const Task task : {Task::Next, Task::Autoregressive}) {
    for (const bool observed : {false, true}) {
      Sequence seq = testing::make_room_sequence(20);
      if (observed) seq = with_observation_channel(seq);
      const eval::ProtocolSpec spec = eval::protocol_spec(task);
      eval::HistoryVoteForecaster vote;
      eval::ModelForecaster geo(model, "geo", 1);
      EvalResult a, b;
      eval::evaluate_sequence(vote, seq, spec, Region::Whole, "room", a);
      eval::evaluate_sequence(geo, seq, spec, Region::Whole, "room", b);
      EXPECT_EQ(a.pooled, b.pooled) << eval::task_name(task) << " observed " << observed;
      EXPECT_GT(score(a.pooled).iou, 0.5);
    }
  }
}

TEST(HistoryVote, KeepsTheLastSixteenObservationsAndIgnoresItsOwnForecasts) {
  const Sequence seq = testing::make_room_sequence(20);
  eval::HistoryVoteForecaster vote;
  vote.reset(seq.grid);
  std::vector<std::uint8_t> out(seq.grid.voxel_count());
  EXPECT_THROW(vote.forecast(eval::pose_of(seq.frames[1]), out), std::logic_error);
  // Only unknown frames: every voxel forecast empty.
  const std::vector<std::uint8_t> blind(seq.grid.voxel_count(), kUnknown);
  vote.observe({eval::pose_of(seq.frames[0]), blind, {}, false});
  vote.forecast(eval::pose_of(seq.frames[1]), out);
  EXPECT_TRUE(std::all_of(out.begin(), out.end(), [](std::uint8_t v) { return v == kEmpty; }));
  // A fed-back forecast is not a vote.
  std::vector<std::uint8_t> chairs(seq.grid.voxel_count(), to_u8(Label::Chair));
  vote.observe({eval::pose_of(seq.frames[1]), chairs, {}, true});
  vote.forecast(eval::pose_of(seq.frames[1]), out);
  EXPECT_TRUE(std::all_of(out.begin(), out.end(), [](std::uint8_t v) { return v == kEmpty; }));
  // An observed frame warped onto itself is its own forecast where known (empty elsewhere).
  eval::HistoryVoteForecaster one;
  one.reset(seq.grid);
  one.observe({eval::pose_of(seq.frames[2]), seq.frames[2].labels, {}, false});
  one.forecast(eval::pose_of(seq.frames[2]), out);
  for (std::size_t v = 0; v < out.size(); ++v) {
    const std::uint8_t want =
        seq.frames[2].labels[v] == kUnknown ? kEmpty : seq.frames[2].labels[v];
    ASSERT_EQ(out[v], want) << v;
  }
}

// A person (class 12 of a 13-class table) walking through the test room.
Sequence with_walking_person(Sequence seq) {
  seq.classes = classes_with_person();
  const GridSpec& g = seq.grid;
  for (std::size_t t = 0; t < seq.frames.size(); ++t) {
    Frame& f = seq.frames[t];
    const double s = static_cast<double>(g.voxel_size);
    for (int i = 0; i < g.dims[0]; ++i)
      for (int j = 0; j < g.dims[1]; ++j)
        for (int k = 0; k < g.dims[2]; ++k) {
          const Eigen::Vector4d p = to_eigen(f.grid_to_world) *
                                    Eigen::Vector4d((i + 0.5) * s, (j + 0.5) * s, (k + 0.5) * s, 1);
          const double cx = 1.0 + 0.1 * static_cast<double>(t), cy = 1.2;
          if (std::abs(p.x() - cx) < 0.2 && std::abs(p.y() - cy) < 0.15 && p.z() > 0 &&
              p.z() < 1.7) {
            f.labels[g.index(i, j, k)] = kPerson;
          }
        }
  }
  return seq;
}

TEST(EvalProtocol, DynamicRegionIsWhereAPersonIsOrWas) {
  const Sequence seq = with_walking_person(testing::make_room_sequence(20));
  RecordingForecaster f;
  EvalResult whole, dyn;
  eval::evaluate_sequence(f, seq, eval::protocol_spec(Task::Next), Region::Whole, "room", whole);
  eval::evaluate_sequence(f, seq, eval::protocol_spec(Task::Next), Region::Dynamic, "room", dyn);
  EXPECT_EQ(dyn.region, "dynamic");
  EXPECT_GT(dyn.pooled.total(), 0u);
  EXPECT_LT(dyn.pooled.total(), whole.pooled.total() / 10);
  EXPECT_EQ(whole.pooled.classes, 13);
  // The person class is scored (and named in the report).
  const nlohmann::json j = eval::to_json(whole);
  EXPECT_TRUE(j["per_class_iou"].contains("person"));
  // Without people the region is empty.
  RecordingForecaster g;
  EvalResult none;
  eval::evaluate_sequence(g, testing::make_room_sequence(20), eval::protocol_spec(Task::Next),
                          Region::Dynamic, "room", none);
  EXPECT_EQ(none.pooled.total(), 0u);
}

TEST(Motion, MovesAPersonOnAndEqualsTheVoteWithoutPeople) {
  const auto run = [](eval::Forecaster& f, const Sequence& seq) {
    EvalResult r;
    eval::evaluate_sequence(f, seq, eval::protocol_spec(Task::Next), Region::Whole, "room", r);
    return r;
  };
  {
    eval::MotionForecaster m;
    eval::HistoryVoteForecaster v;
    const Sequence plain = testing::make_room_sequence(20);
    EXPECT_EQ(run(m, plain).pooled, run(v, plain).pooled);
  }
  const Sequence seq = with_walking_person(testing::make_room_sequence(20));
  eval::MotionForecaster m;
  eval::HistoryVoteForecaster v;
  const Scores sm = score(run(m, seq).pooled), sv = score(run(v, seq).pooled);
  const auto person = static_cast<std::size_t>(kPerson - 1);
  EXPECT_GT(sm.per_class[person], sv.per_class[person])
      << "moving the person on beats leaving it where the vote puts it";
}

TEST(EvalProtocol, ModelsRefuseDataOfAnotherClassTable) {
  const auto model = Model::load(OCCWM_GEO_MODEL);
  const Sequence seq = with_walking_person(testing::make_room_sequence(20));
  eval::ModelForecaster geo(model, "roboocc-geo-small", 1);
  EvalResult r;
  try {
    eval::evaluate_sequence(geo, seq, eval::protocol_spec(Task::Next), Region::Whole, "room", r);
    FAIL() << "a 12-class model forecast 13-class data";
  } catch (const std::invalid_argument& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("13 classes"), std::string::npos) << msg;
    EXPECT_NE(msg.find("person"), std::string::npos) << msg;
    EXPECT_NE(msg.find("12 classes"), std::string::npos) << msg;
  }
}

TEST(EvalProtocol, AutoregressiveFeedsItsOwnForecastsBack) {
  const Sequence seq = testing::make_room_sequence(14);
  RecordingForecaster f;
  EvalResult r;
  eval::evaluate_sequence(f, seq, eval::protocol_spec(Task::Autoregressive), Region::Whole, "room",
                          r);
  EXPECT_EQ(r.frames_evaluated, 6u);
  ASSERT_EQ(r.steps.size(), 6u);
  ASSERT_EQ(f.forecast_for, (std::vector<std::uint32_t>{6, 7, 8, 9, 10, 11}));
  ASSERT_EQ(f.observed.size(), 11u);  // GT 0..5, then forecasts of 6..10
  for (std::uint32_t t = 0; t < 6; ++t) {
    EXPECT_EQ(f.observed[t].index, t);
    EXPECT_FALSE(f.observed[t].predicted);
    EXPECT_EQ(f.observed[t].labels, seq.frames[t].labels);
  }
  for (std::size_t s = 0; s < 5; ++s) {
    const auto& o = f.observed[6 + s];
    EXPECT_EQ(o.index, 6 + s);
    EXPECT_TRUE(o.predicted);
    EXPECT_EQ(o.labels, f.outputs[s]);  // step s's own forecast, not ground truth
  }
  for (const auto& c : r.steps) EXPECT_GT(c.total(), 0u);
}

TEST(EvalProtocol, StepsPoolIntoTheTotal) {
  const Sequence seq = testing::make_room_sequence(12);
  eval::PoseWarpForecaster f;
  EvalResult r;
  eval::evaluate_sequence(f, seq, eval::protocol_spec(Task::Autoregressive), Region::Whole, "x", r);
  Confusion sum;
  for (const auto& c : r.steps) sum.merge(c);
  EXPECT_EQ(sum, r.pooled);
  // Report: iou/miou are the mean of the per-step values, in percent.
  const auto j = eval::to_json(r);
  double iou = 0.0, miou = 0.0;
  ASSERT_EQ(j["steps"].size(), 6u);
  for (const auto& s : j["steps"]) {
    iou += s["iou"].get<double>();
    miou += s["miou"].get<double>();
  }
  EXPECT_NEAR(j["iou"].get<double>(), iou / 6, 1e-9);
  EXPECT_NEAR(j["miou"].get<double>(), miou / 6, 1e-9);
  EXPECT_NEAR(j["pooled"]["iou"].get<double>(), 100.0 * score(r.pooled).iou, 1e-9);
  EXPECT_EQ(j["units"], "percent");
  EXPECT_EQ(j["steps"][0]["step"], 1);
}

TEST(EvalProtocol, TooFewFramesIsAnErrorNamingTheScene) {
  const Sequence seq = testing::make_room_sequence(16);
  eval::CopyLastForecaster f;
  EvalResult r;
  try {
    eval::evaluate_sequence(f, seq, eval::protocol_spec(Task::Next), Region::Whole,
                            "scene16.occseq", r);
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("scene16.occseq"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("17"), std::string::npos);
  }
  const Sequence ar = testing::make_room_sequence(11);
  EvalResult r2;
  EXPECT_THROW(eval::evaluate_sequence(f, ar, eval::protocol_spec(Task::Autoregressive),
                                       Region::Whole, "s", r2),
               FormatError);
}

TEST(EvalProtocol, ViewRegionNeedsMasksAndCountsOnlyInView) {
  eval::CopyLastForecaster f;
  const Sequence nomask = testing::make_room_sequence(17, "nomask", false);
  EvalResult r;
  EXPECT_THROW(eval::evaluate_sequence(f, nomask, eval::protocol_spec(Task::Next), Region::View,
                                       "nomask.occseq", r),
               FormatError);
  const Sequence seq = testing::make_room_sequence(17);
  EvalResult whole, view;
  eval::evaluate_sequence(f, seq, eval::protocol_spec(Task::Next), Region::Whole, "a", whole);
  eval::evaluate_sequence(f, seq, eval::protocol_spec(Task::Next), Region::View, "a", view);
  std::uint64_t in_view_known = 0;
  for (std::size_t t = 1; t <= 16; ++t) {
    for (std::size_t i = 0; i < seq.grid.voxel_count(); ++i) {
      in_view_known += seq.frames[t].in_view[i] && seq.frames[t].labels[i] != kUnknown;
    }
  }
  EXPECT_EQ(view.pooled.total(), in_view_known);
  EXPECT_LT(view.pooled.total(), whole.pooled.total());
}

TEST(EvalProtocol, StaticSceneCopyLastScoresHundred) {
  Sequence seq = testing::make_room_sequence(1);
  for (int t = 1; t < 17; ++t) {
    Frame f = seq.frames[0];
    f.index = static_cast<std::uint32_t>(t);
    seq.frames.push_back(f);
  }
  eval::CopyLastForecaster f;
  EvalResult r;
  eval::evaluate_sequence(f, seq, eval::protocol_spec(Task::Next), Region::Whole, "s", r);
  const Scores s = score(r.pooled);
  EXPECT_DOUBLE_EQ(s.iou, 1.0);
  EXPECT_DOUBLE_EQ(s.miou, 1.0);
}

class EvalFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::temp_dir("evalfiles");
    fs::create_directories(dir_ / "val");
    write_sequence(dir_ / "val" / "a.occseq", testing::make_room_sequence(17, "scene_a"), kFast);
    write_sequence(dir_ / "val" / "b.occseq", testing::make_room_sequence(18, "scene_b"), kFast);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(EvalFiles, EvaluatesEveryFileDeterministically) {
  const auto files = eval::resolve_data_files(dir_, "val", false);
  ASSERT_EQ(files.size(), 2u);
  eval::EvalOptions one;
  one.threads = 1;
  eval::EvalOptions two;
  two.threads = 2;
  const auto f = eval::baseline_factory("pose-warp");
  const EvalResult a = eval::evaluate_files(f, files, Task::Next, Region::Whole, one);
  const EvalResult b = eval::evaluate_files(f, files, Task::Next, Region::Whole, two);
  EXPECT_EQ(a.scenes, 2u);
  EXPECT_EQ(a.frames_evaluated, 32u);
  EXPECT_EQ(a.method, "pose-warp");
  EXPECT_EQ(a.task, "next");
  EXPECT_EQ(a.pooled, b.pooled);
  const auto j = eval::to_json(a);
  for (const char* k : {"task", "region", "method", "scenes", "frames_evaluated", "iou", "miou",
                        "per_class_iou", "units"}) {
    EXPECT_TRUE(j.contains(k)) << k;
  }
  EXPECT_FALSE(j.contains("steps"));
  // The room never shows a TV: absent, reported as null, not as 100.
  EXPECT_TRUE(j["per_class_iou"]["tvs"].is_null());
  const std::string md = eval::to_markdown(a);
  EXPECT_NE(md.find("| pose-warp |"), std::string::npos);
  EXPECT_NE(md.find("mIoU"), std::string::npos);
}

TEST_F(EvalFiles, ResolvesSplitsAndReportsMissingOnes) {
  EXPECT_EQ(eval::resolve_data_files(dir_ / "val", "val", false).size(), 2u);  // flat dir
  EXPECT_EQ(eval::resolve_data_files(dir_ / "val" / "a.occseq", "val", false).size(), 1u);
  EXPECT_THROW(eval::resolve_data_files(dir_, "train", true), IoError);
  EXPECT_THROW(eval::resolve_data_files(dir_ / "nothing", "val", false), IoError);
}

TEST_F(EvalFiles, FailingFileIsNamed) {
  write_sequence(dir_ / "val" / "c.occseq", testing::make_room_sequence(5, "scene_c"), kFast);
  const auto files = eval::resolve_data_files(dir_, "val", false);
  try {
    eval::evaluate_files(eval::baseline_factory("copy-last"), files, Task::Next, Region::Whole);
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("c.occseq"), std::string::npos);
  }
}

TEST_F(EvalFiles, ScoringGroundTruthAgainstItselfGivesHundred) {
  const auto gt = eval::resolve_data_files(dir_, "val", false);
  const EvalResult r = eval::score_prediction_files(gt, gt, Region::Whole, "gt");
  EXPECT_EQ(r.task, "files");
  EXPECT_EQ(r.scenes, 2u);
  EXPECT_EQ(r.frames_evaluated, 35u);
  const auto j = eval::to_json(r);
  EXPECT_DOUBLE_EQ(j["iou"].get<double>(), 100.0);
  EXPECT_DOUBLE_EQ(j["miou"].get<double>(), 100.0);
  const EvalResult v = eval::score_prediction_files(gt, gt, Region::View, "gt");
  EXPECT_DOUBLE_EQ(score(v.pooled).miou, 1.0);
}

TEST_F(EvalFiles, ScoresOnlyPredictedFramesMatchedBySceneAndIndex) {
  const auto gt = eval::resolve_data_files(dir_, "val", false);
  const Sequence b = read_sequence(dir_ / "val" / "b.occseq");
  // Forecasts of frames 3 and 7 of scene_b, in a different order, stored under another name.
  Sequence pred = b;
  pred.frames = {b.frames[7], b.frames[3]};
  pred.source = "test forecasts";
  eval::copy_last(b.frames[2].labels, pred.frames[1].labels);  // frame 3 forecast = frame 2
  const fs::path pdir = dir_ / "pred";
  fs::create_directories(pdir);
  write_sequence(pdir / "forecast.occseq", pred, kFast);
  const EvalResult r =
      eval::score_prediction_files({pdir / "forecast.occseq"}, gt, Region::Whole, "forecast");
  EXPECT_EQ(r.frames_evaluated, 2u);
  EXPECT_EQ(r.scenes, 1u);
  Confusion want;
  want.add(b.frames[7].labels, b.frames[7].labels);
  std::vector<std::uint8_t> f3(b.frames[2].labels.size());
  eval::copy_last(b.frames[2].labels, f3);
  want.add(b.frames[3].labels, f3);
  EXPECT_EQ(r.pooled, want);

  // A frame index the ground truth lacks, and a scene it lacks, are errors naming the file.
  Sequence bad = pred;
  bad.frames[0].index = 99;
  write_sequence(pdir / "bad.occseq", bad, kFast);
  try {
    eval::score_prediction_files({pdir / "bad.occseq"}, gt, Region::Whole, "x");
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.occseq"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("99"), std::string::npos);
  }
  Sequence other = pred;
  other.scene_id = "scene_zzz";
  write_sequence(pdir / "other.occseq", other, kFast);
  EXPECT_THROW(eval::score_prediction_files({pdir / "other.occseq"}, gt, Region::Whole, "x"),
               FormatError);
}

// ---------------------------------------------------------------------------------------------
// Sliding windows

std::vector<std::size_t> starts(std::size_t frames, Task t, int stride) {
  return eval::window_starts(frames, eval::protocol_spec(t), stride);
}

TEST(EvalWindows, DefaultStrideIsSixteenForNextAndTwelveForAutoregressive) {
  EXPECT_EQ(eval::default_stride(eval::protocol_spec(Task::Next)), 16);
  EXPECT_EQ(eval::default_stride(eval::protocol_spec(Task::Autoregressive)), 12);
  // The reference's range(0, len - need + 1, stride).
  EXPECT_EQ(starts(100, Task::Next, 0), (std::vector<std::size_t>{0, 16, 32, 48, 64, 80}));
  EXPECT_EQ(starts(100, Task::Autoregressive, 0),
            (std::vector<std::size_t>{0, 12, 24, 36, 48, 60, 72, 84}));
  EXPECT_EQ(starts(33, Task::Next, 0), (std::vector<std::size_t>{0, 16}));
  EXPECT_EQ(starts(32, Task::Next, 0), (std::vector<std::size_t>{0}));
}

TEST(EvalWindows, ExplicitStride) {
  EXPECT_EQ(starts(20, Task::Next, 3), (std::vector<std::size_t>{0, 3}));
  EXPECT_EQ(starts(20, Task::Autoregressive, 4), (std::vector<std::size_t>{0, 4, 8}));
  EXPECT_EQ(starts(19, Task::Next, 1), (std::vector<std::size_t>{0, 1, 2}));
  EXPECT_EQ(starts(30, Task::Next, 100), (std::vector<std::size_t>{0}));
}

TEST(EvalWindows, SceneExactlyOneWindowLongGivesOneWindow) {
  EXPECT_EQ(starts(17, Task::Next, 0), (std::vector<std::size_t>{0}));
  EXPECT_EQ(starts(17, Task::Next, 1), (std::vector<std::size_t>{0}));
  EXPECT_EQ(starts(12, Task::Autoregressive, 0), (std::vector<std::size_t>{0}));
  EXPECT_EQ(starts(12, Task::Autoregressive, 5), (std::vector<std::size_t>{0}));
}

TEST(EvalWindows, ShorterSceneAndNegativeStrideAreRefused) {
  try {
    (void)eval::window_starts(16, eval::protocol_spec(Task::Next), 0, "scene16.occseq");
    FAIL();
  } catch (const FormatError& e) {  // the message evaluate_sequence gives
    const std::string msg = e.what();
    EXPECT_NE(msg.find("scene16.occseq: has 16 frames"), std::string::npos) << msg;
    EXPECT_NE(msg.find("needs at least 17"), std::string::npos) << msg;
  }
  EXPECT_THROW((void)starts(11, Task::Autoregressive, 0), FormatError);
  EXPECT_THROW((void)starts(100, Task::Next, -1), std::invalid_argument);
}

class EvalSliding : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::temp_dir("evalsliding");
    long_ = testing::make_room_sequence(40, "scene_long");
    write_sequence(dir_ / "long.occseq", long_, kFast);
    write_sequence(dir_ / "short.occseq", testing::make_room_sequence(17, "scene_short"), kFast);
    files_ = {dir_ / "long.occseq", dir_ / "short.occseq"};
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Every window of `seq` cut out as a sequence of its own, each evaluated from a new forecaster.
  [[nodiscard]] static EvalResult cut_out(const Sequence& seq, Task t, int stride, Region region) {
    const eval::ProtocolSpec spec = eval::protocol_spec(t);
    const auto need = static_cast<std::ptrdiff_t>(spec.frames_needed());
    EvalResult r;
    for (const std::size_t start : eval::window_starts(seq.frames.size(), spec, stride)) {
      Sequence w = seq;
      const auto first = seq.frames.begin() + static_cast<std::ptrdiff_t>(start);
      w.frames.assign(first, first + need);
      eval::PoseWarpForecaster f;
      eval::evaluate_sequence(f, w, spec, region, "window", r);
    }
    return r;
  }

  fs::path dir_;
  Sequence long_;
  std::vector<fs::path> files_;
};

TEST_F(EvalSliding, EqualsEachWindowCutOutAsItsOwnSequence) {
  const auto make = eval::baseline_factory("pose-warp");
  for (const Task t : {Task::Next, Task::Autoregressive}) {
    for (const int stride : {0, 5}) {
      for (const Region region : {Region::Whole, Region::View}) {
        SCOPED_TRACE(std::string(eval::task_name(t)) + " stride " + std::to_string(stride) + " " +
                     std::string(eval::region_name(region)));
        eval::EvalOptions opts;
        opts.sliding = true;
        opts.stride = stride;
        opts.threads = 1;
        const EvalResult got = eval::evaluate_files(make, {files_[0]}, t, region, opts);
        const EvalResult want = cut_out(long_, t, stride, region);
        EXPECT_EQ(got.scenes, 1u);
        EXPECT_EQ(got.windows, want.scenes);
        EXPECT_GT(got.windows, 1u);
        EXPECT_EQ(got.frames_evaluated, want.frames_evaluated);
        EXPECT_EQ(got.pooled, want.pooled);
        EXPECT_EQ(got.steps, want.steps);
        EXPECT_TRUE(got.sliding);
        EXPECT_EQ(got.window_stride,
                  stride > 0 ? stride : eval::default_stride(eval::protocol_spec(t)));
      }
    }
  }
}

TEST_F(EvalSliding, CountsScenesAndWindowsIndependentlyOfThreads) {
  const auto make = eval::baseline_factory("copy-last");
  eval::EvalOptions one;
  one.sliding = true;
  one.threads = 1;
  eval::EvalOptions two = one;
  two.threads = 2;
  const EvalResult a = eval::evaluate_files(make, files_, Task::Next, Region::Whole, one);
  const EvalResult b = eval::evaluate_files(make, files_, Task::Next, Region::Whole, two);
  // 40 frames: windows at 0 and 16; 17 frames: one window.
  EXPECT_EQ(a.scenes, 2u);
  EXPECT_EQ(a.windows, 3u);
  EXPECT_EQ(a.frames_evaluated, 48u);
  EXPECT_EQ(a.pooled, b.pooled);
  EXPECT_EQ(a.steps, b.steps);
  const auto j = eval::to_json(a);
  EXPECT_EQ(j["sliding"], true);
  EXPECT_EQ(j["windows"], 3);
  EXPECT_EQ(j["window_stride"], 16);
  EXPECT_EQ(j["scenes"], 2);
  EXPECT_NE(eval::to_markdown(a).find("3 windows (stride 16) of 2 scenes"), std::string::npos);
  // Without sliding: the first window of each scene; the same keys, stride null.
  const EvalResult first = eval::evaluate_files(make, files_, Task::Next, Region::Whole);
  EXPECT_EQ(first.windows, 2u);
  EXPECT_EQ(first.frames_evaluated, 32u);
  const auto jf = eval::to_json(first);
  EXPECT_EQ(jf["sliding"], false);
  EXPECT_EQ(jf["windows"], 2);
  EXPECT_TRUE(jf["window_stride"].is_null());
  EXPECT_NE(eval::to_markdown(first).find("; 2 scenes,"), std::string::npos);
}

TEST_F(EvalSliding, EachWindowStartsFromAFreshlyResetForecaster) {
  RecordingForecaster rec;
  EvalResult r;
  const eval::ProtocolSpec spec = eval::protocol_spec(Task::Autoregressive);
  eval::evaluate_window(rec, long_, 12, spec, Region::Whole, "long", r);
  EXPECT_EQ(rec.resets, 1);
  EXPECT_EQ(r.windows, 1u);
  EXPECT_EQ(r.scenes, 0u);
  ASSERT_EQ(rec.observed.size(), 11u);  // GT 12..17, then forecasts of 18..22
  for (std::uint32_t t = 0; t < 6; ++t) EXPECT_EQ(rec.observed[t].index, 12 + t);
  EXPECT_EQ(rec.forecast_for, (std::vector<std::uint32_t>{18, 19, 20, 21, 22, 23}));
  // A window that does not fit is an error naming the file and the position.
  try {
    eval::evaluate_window(rec, long_, 30, spec, Region::Whole, "long.occseq", r);
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("long.occseq: the window at frame position 30"),
              std::string::npos)
        << e.what();
  }
}

TEST_F(EvalSliding, ShortSceneAndBadStrideAreErrorsNamingTheFile) {
  write_sequence(dir_ / "tiny.occseq", testing::make_room_sequence(10, "scene_tiny"), kFast);
  eval::EvalOptions opts;
  opts.sliding = true;
  try {
    eval::evaluate_files(eval::baseline_factory("copy-last"), {files_[0], dir_ / "tiny.occseq"},
                         Task::Autoregressive, Region::Whole, opts);
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("tiny.occseq: has 10 frames"), std::string::npos)
        << e.what();
  }
  opts.stride = -2;
  EXPECT_THROW(eval::evaluate_files(eval::baseline_factory("copy-last"), files_, Task::Next,
                                    Region::Whole, opts),
               std::invalid_argument);
}

}  // namespace
}  // namespace occwm
