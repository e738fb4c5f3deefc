#pragma once
// Occupancy forecasting metrics, following the OccWorld / EmbodiedOcc protocol:
// - a 12x12 confusion matrix (GT label x predicted label over 0..11) accumulated over the whole
//   evaluated set, not averaged per frame;
// - voxels whose ground truth is 255 (unknown) are excluded;
// - IoU is the geometric occupied (1..11) versus empty (0) IoU;
// - per-class IoU for classes 1..C-1 (C = the class table's size, 12 standard, 13 with person) and
//   mIoU = their mean.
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
  // The class count of the table scored (labels 0..classes-1): 12 for the standard table, 13 with
  // the people track's person class; at most kMaxClasses.
  int classes = kNumClasses;
  // counts[gt * kMaxClasses + pred]
  std::array<std::uint64_t, kMaxClasses * kMaxClasses> counts{};

  Confusion() = default;
  // Throws std::invalid_argument unless 2 <= classes <= kMaxClasses.
  explicit Confusion(int classes);

  // Adds one frame. gt and pred have the same size; mask, if non-empty, has that size too and
  // only voxels with mask != 0 are counted. Throws std::invalid_argument on size mismatch or on
  // labels outside 0..classes-1 / 255.
  void add(std::span<const std::uint8_t> gt, std::span<const std::uint8_t> pred,
           std::span<const std::uint8_t> mask = {});
  // Adds the counts; an empty confusion takes the other's class count. Throws
  // std::invalid_argument when both hold counts of different class counts.
  void merge(const Confusion& other);
  [[nodiscard]] std::uint64_t total() const;
  bool operator==(const Confusion&) const = default;
};

struct Scores {
  int classes = kNumClasses;                        // per_class holds classes - 1 entries
  double iou = 0.0;                                 // geometric, in [0, 1]
  double miou = 0.0;                                // mean over present classes
  std::array<double, kMaxClasses - 1> per_class{};  // index c-1 for class c; NaN when absent
  std::array<bool, kMaxClasses - 1> present{};
  std::uint64_t voxels = 0;  // voxels counted (GT known, inside the region)
};

Scores score(const Confusion& c);

}  // namespace occwm
