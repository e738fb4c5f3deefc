#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numbers>

#include "occwm/eval/stats.h"
#include "occwm/geometry_eigen.h"
#include "test_eval_helpers.h"

namespace occwm {
namespace {

// Two frames of a 2x2x2 grid, labels chosen by hand:
//   frame 0: 255 255 0 0 0 2 3 3   (mask: first four voxels in view)
//   frame 1: 255 0 0 0 0 0 2 5     (no mask)
// The camera moves by (0.3, 0.4, 0) = 0.5 m and turns 90 degrees about its z axis.
Sequence hand_sequence() {
  Sequence s;
  s.scene_id = "hand";
  s.grid.dims = {2, 2, 2};
  Frame a;
  a.index = 0;
  a.labels = {255, 255, 0, 0, 0, 2, 3, 3};
  a.in_view = {1, 1, 1, 1, 0, 0, 0, 0};
  Frame b;
  b.index = 1;
  b.labels = {255, 0, 0, 0, 0, 0, 2, 5};
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() =
      Eigen::AngleAxisd(std::numbers::pi / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  m(0, 3) = 0.3;
  m(1, 3) = 0.4;
  b.cam_to_world = from_eigen(m);
  s.frames = {a, b};
  return s;
}

TEST(Stats, HandBuiltSequenceMatchesHandComputedValues) {
  const eval::DatasetStats st = eval::compute_stats(hand_sequence());
  EXPECT_EQ(st.sequences, 1u);
  EXPECT_EQ(st.frames, 2u);
  EXPECT_EQ(st.voxels, 16u);
  EXPECT_DOUBLE_EQ(st.unknown_fraction(), 3.0 / 16.0);
  EXPECT_DOUBLE_EQ(st.empty_fraction_of_known(), 8.0 / 13.0);
  EXPECT_EQ(st.occupied(), 5u);
  EXPECT_DOUBLE_EQ(st.class_share_of_occupied(2), 2.0 / 5.0);  // floor
  EXPECT_DOUBLE_EQ(st.class_share_of_occupied(3), 2.0 / 5.0);  // wall
  EXPECT_DOUBLE_EQ(st.class_share_of_occupied(5), 1.0 / 5.0);  // chair
  EXPECT_DOUBLE_EQ(st.class_share_of_occupied(1), 0.0);
  EXPECT_EQ(st.masked_frames, 1u);
  EXPECT_DOUBLE_EQ(st.in_view_fraction(), 4.0 / 8.0);
  EXPECT_DOUBLE_EQ(st.known_fraction_in_view(), 2.0 / 4.0);
  EXPECT_NEAR(st.mean_translation_m(), 0.5, 1e-6);
  EXPECT_NEAR(st.mean_rotation_deg(), 90.0, 1e-3);
  EXPECT_EQ(st.classes_missing(),
            (std::vector<std::string>{"ceiling", "window", "bed", "sofa", "table", "tvs",
                                      "furniture", "objects"}));

  const auto j = eval::to_json(st);
  EXPECT_EQ(j["frames"], 2);
  EXPECT_DOUBLE_EQ(j["unknown_fraction"].get<double>(), 3.0 / 16.0);
  EXPECT_DOUBLE_EQ(j["empty_fraction_of_known"].get<double>(), 8.0 / 13.0);
  ASSERT_EQ(j["class_share_of_occupied"].size(), 11u);
  EXPECT_DOUBLE_EQ(j["class_share_of_occupied"]["floor"].get<double>(), 0.4);
  EXPECT_DOUBLE_EQ(j["class_share_of_occupied"]["tvs"].get<double>(), 0.0);
  EXPECT_EQ(j["in_view"]["frames_with_mask"], 1);
}

TEST(Stats, FilesAreMergedAndMarkdownShowsTheRealColumn) {
  const auto dir = testing::temp_dir("stats");
  const Sequence h = hand_sequence();
  write_sequence(dir / "a.occseq", h, testing::kFast);
  Sequence h2 = h;
  h2.scene_id = "hand2";
  h2.frames.resize(1);
  write_sequence(dir / "b.occseq", h2, testing::kFast);
  const auto st = eval::compute_stats_files(list_sequence_files(dir), 2);
  EXPECT_EQ(st.sequences, 2u);
  EXPECT_EQ(st.frames, 3u);
  EXPECT_EQ(st.voxels, 24u);
  EXPECT_EQ(st.unknown, 5u);
  EXPECT_EQ(st.motion_pairs, 1u);
  const std::string md = eval::to_markdown({{"hand", st}});
  EXPECT_NE(md.find("Occ-ScanNet (real)"), std::string::npos);
  EXPECT_NE(md.find("| 59.9 |"), std::string::npos);
  EXPECT_NE(md.find("| 22.3 |"), std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(Stats, EmptyStatsAreNullNotZero) {
  const eval::DatasetStats st;
  const auto j = eval::to_json(st);
  EXPECT_TRUE(j["unknown_fraction"].is_null());
  EXPECT_TRUE(j["mean_translation_m"].is_null());
  EXPECT_TRUE(j["in_view"].is_null());
}

}  // namespace
}  // namespace occwm
