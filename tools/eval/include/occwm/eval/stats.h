#pragma once
// Dataset statistics of occupancy sequences, to compare a data set (e.g. the synthetic one)
// with the real Occ-ScanNet local grids (docs/real-data-facts.md).
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "occwm/classes.h"
#include "occwm/metrics.h"
#include "occwm/sequence.h"

namespace occwm::eval {

struct DatasetStats {
  std::uint64_t sequences = 0;
  std::uint64_t frames = 0;
  std::uint64_t voxels = 0;
  int classes = kNumClasses;                              // the largest class table seen
  std::array<std::uint64_t, kMaxClasses> class_voxels{};  // label 0..classes-1
  std::uint64_t unknown = 0;                              // label 255
  // Frames with an in-view mask, their voxels, the voxels in view and the known voxels in view.
  std::uint64_t masked_frames = 0;
  std::uint64_t masked_voxels = 0;
  std::uint64_t in_view = 0;
  std::uint64_t in_view_known = 0;
  // Camera motion between consecutive frames (file order) within each sequence.
  std::uint64_t motion_pairs = 0;
  double translation_sum_m = 0.0;
  double rotation_sum_deg = 0.0;
  // The observation channel (format 1.2): frames with observed labels, the observation scored
  // against the ground truth's known voxels (whole grid and inside the in-view mask), and the
  // voxels the observation knows.
  std::uint64_t observed_frames = 0;
  std::uint64_t observed_voxels = 0;
  std::uint64_t observed_known = 0;
  Confusion observed_vs_truth;
  Confusion observed_vs_truth_in_view;
  // Odometry drift: frames with an observed pose, and per consecutive pair the error of the
  // believed relative motion against the true one (translation m, rotation deg), plus the
  // believed pose's error relative to 16 frames earlier.
  std::uint64_t drift_pairs = 0;
  double drift_translation_sum_m = 0.0;
  double drift_rotation_sum_deg = 0.0;
  std::uint64_t drift16_pairs = 0;
  double drift16_translation_sum_m = 0.0;
  double drift16_rotation_sum_deg = 0.0;

  void merge(const DatasetStats& o);

  // Derived values; NaN where the denominator is zero.
  [[nodiscard]] std::uint64_t known() const { return voxels - unknown; }
  [[nodiscard]] std::uint64_t occupied() const;
  [[nodiscard]] double unknown_fraction() const;              // of all voxels
  [[nodiscard]] double empty_fraction_of_known() const;       // empty / known
  [[nodiscard]] double class_share_of_occupied(int c) const;  // c in 1..classes-1
  [[nodiscard]] double in_view_fraction() const;              // in view / voxels of masked frames
  [[nodiscard]] double known_fraction_in_view() const;        // known / in view
  [[nodiscard]] double mean_translation_m() const;
  [[nodiscard]] double mean_rotation_deg() const;
  [[nodiscard]] std::vector<std::string> classes_missing() const;  // classes never seen
};

DatasetStats compute_stats(const Sequence& seq);
// Reads the files on OpenMP threads (threads 0 = default); errors name the file.
DatasetStats compute_stats_files(const std::vector<std::filesystem::path>& files, int threads = 0);

// The real Occ-ScanNet statistics (docs/real-data-facts.md), fractions.
struct RealStats {
  static constexpr double unknown_fraction = 0.599;
  static constexpr double empty_fraction_of_known = 0.941;
  // Index c-1 for class c (ceiling .. objects).
  static constexpr std::array<double, kNumSemantic> class_share{
      0.004, 0.223, 0.204, 0.017, 0.109, 0.053, 0.069, 0.117, 0.001, 0.154, 0.049};
};

// JSON object: frames, sequences, voxels, unknown_fraction, empty_fraction_of_known,
// occupied_fraction_of_known, class_share_of_occupied {name: fraction}, classes_missing,
// in_view (null without masks), mean_translation_m, mean_rotation_deg (fractions, not percent).
nlohmann::json to_json(const DatasetStats& s);
// Markdown table: one column per (name, stats), then the real Occ-ScanNet column.
std::string to_markdown(const std::vector<std::pair<std::string, DatasetStats>>& columns);

}  // namespace occwm::eval
