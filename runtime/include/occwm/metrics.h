#pragma once
// Occupancy forecasting metrics, following the OccWorld / EmbodiedOcc protocol:
// - a 12x12 confusion matrix (GT label x predicted label over 0..11) accumulated over the whole
//   evaluated set, not averaged per frame;
// - voxels whose ground truth is 255 (unknown) are excluded;
// - IoU is the geometric occupied (1..11) versus empty (0) IoU;
// - per-class IoU for classes 1..11 and mIoU = their mean.
// Absent classes: a class with TP + FP + FN == 0 has no defined IoU. It is reported as absent
// (NaN in C++, null in JSON) and left out of the mIoU mean, never scored 1.0. mIoU is NaN if
// all classes are absent.
// A predicted 255 is counted as empty: forecasts have no "unknown" class and the baselines
// fill voxels they have no source for with empty (docs/metrics.md).
#include <array>
#include <cstdint>
#include <span>
#include <string>

#include "occwm/classes.h"

namespace occwm {

struct Confusion {
  // counts[gt * kNumClasses + pred]
  std::array<std::uint64_t, kNumClasses * kNumClasses> counts{};

  // Adds one frame. gt and pred have the same size; mask, if non-empty, has that size too and
  // only voxels with mask != 0 are counted. Throws std::invalid_argument on size mismatch or on
  // labels outside 0..11 / 255.
  void add(std::span<const std::uint8_t> gt, std::span<const std::uint8_t> pred,
           std::span<const std::uint8_t> mask = {});
  void merge(const Confusion& other);
  [[nodiscard]] std::uint64_t total() const;
  bool operator==(const Confusion&) const = default;
};

struct Scores {
  double iou = 0.0;                              // geometric, in [0, 1]
  double miou = 0.0;                             // mean over present classes
  std::array<double, kNumSemantic> per_class{};  // index c-1 for class c; NaN when absent
  std::array<bool, kNumSemantic> present{};
  std::uint64_t voxels = 0;  // voxels counted (GT known, inside the region)
};

Scores score(const Confusion& c);

}  // namespace occwm
