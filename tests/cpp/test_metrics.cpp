#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "occwm/metrics.h"

namespace occwm {
namespace {

TEST(Metrics, PerfectPredictionScoresOneOnPresentClasses) {
  const std::vector<std::uint8_t> gt{0, 0, 2, 3, 255, 5};
  Confusion c;
  c.add(gt, gt);
  const Scores s = score(c);
  EXPECT_DOUBLE_EQ(s.iou, 1.0);
  EXPECT_DOUBLE_EQ(s.miou, 1.0);
  EXPECT_EQ(s.voxels, 5u);
  EXPECT_TRUE(s.present[1]);   // floor
  EXPECT_FALSE(s.present[0]);  // ceiling absent
  EXPECT_TRUE(std::isnan(s.per_class[0]));
}

TEST(Metrics, HandComputedCase) {
  // gt:   empty empty floor floor wall  unknown
  // pred: floor empty floor wall  wall  floor
  const std::vector<std::uint8_t> gt{0, 0, 2, 2, 3, 255};
  const std::vector<std::uint8_t> pred{2, 0, 2, 3, 3, 2};
  Confusion c;
  c.add(gt, pred);
  const Scores s = score(c);
  // geometric: occupied gt = {2,3,4}, occupied pred = {0,2,3,4} -> TP 3, FP 1, FN 0
  EXPECT_DOUBLE_EQ(s.iou, 3.0 / 4.0);
  // floor: TP 1 (idx2), FP 1 (idx0), FN 1 (idx3) -> 1/3; wall: TP 1, FP 1 (idx3) -> 1/2
  EXPECT_DOUBLE_EQ(s.per_class[1], 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(s.per_class[2], 1.0 / 2.0);
  EXPECT_DOUBLE_EQ(s.miou, (1.0 / 3.0 + 1.0 / 2.0) / 2.0);
}

TEST(Metrics, AccumulatesCountsNotPerFrameMeans) {
  const std::vector<std::uint8_t> gt1{2, 2, 2, 2}, pr1{2, 2, 2, 2};
  const std::vector<std::uint8_t> gt2{2, 0}, pr2{0, 2};
  Confusion c;
  c.add(gt1, pr1);
  c.add(gt2, pr2);
  // floor: TP 4, FP 1, FN 1 -> 4/6 (a per-frame mean would give 0.5)
  EXPECT_DOUBLE_EQ(score(c).per_class[1], 4.0 / 6.0);
}

TEST(Metrics, MaskRestrictsRegionAndPredictedUnknownCountsAsEmpty) {
  const std::vector<std::uint8_t> gt{3, 3, 0}, pred{255, 3, 3}, mask{1, 0, 0};
  Confusion c;
  c.add(gt, pred, mask);
  EXPECT_EQ(c.total(), 1u);
  EXPECT_EQ(c.counts[3 * kMaxClasses + 0], 1u);
}

TEST(Metrics, RejectsInvalidInput) {
  Confusion c;
  const std::vector<std::uint8_t> a{0, 1}, b{0}, bad{0, 12};
  EXPECT_THROW(c.add(a, b), std::invalid_argument);
  EXPECT_THROW(c.add(a, bad), std::invalid_argument);
  EXPECT_THROW(c.add(a, a, b), std::invalid_argument);
  EXPECT_EQ(c.total(), 0u);
}

}  // namespace
}  // namespace occwm
