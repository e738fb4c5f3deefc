#include "occwm/eval/stats.h"
#include "occwm/geometry_eigen.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include <Eigen/Geometry>

#include "occwm/geometry.h"
#include "parallel.h"

namespace occwm::eval {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double ratio(std::uint64_t a, std::uint64_t b) {
  return b == 0 ? kNaN : static_cast<double>(a) / static_cast<double>(b);
}

std::string pct(double f) {
  return std::isnan(f) ? std::string("-") : fmt::format("{:.1f}", f * 100.0);
}

nlohmann::json num_or_null(double v) {
  if (std::isnan(v)) return nullptr;
  return v;
}

}  // namespace

void DatasetStats::merge(const DatasetStats& o) {
  classes = std::max(classes, o.classes);
  sequences += o.sequences;
  frames += o.frames;
  voxels += o.voxels;
  for (std::size_t c = 0; c < class_voxels.size(); ++c) class_voxels[c] += o.class_voxels[c];
  if (observed_vs_truth.classes != o.observed_vs_truth.classes && observed_vs_truth.total() == 0 &&
      o.observed_vs_truth.total() == 0) {
    observed_vs_truth.classes = observed_vs_truth_in_view.classes =
        std::max(observed_vs_truth.classes, o.observed_vs_truth.classes);
  }
  unknown += o.unknown;
  masked_frames += o.masked_frames;
  masked_voxels += o.masked_voxels;
  in_view += o.in_view;
  in_view_known += o.in_view_known;
  motion_pairs += o.motion_pairs;
  translation_sum_m += o.translation_sum_m;
  rotation_sum_deg += o.rotation_sum_deg;
  observed_frames += o.observed_frames;
  observed_voxels += o.observed_voxels;
  observed_known += o.observed_known;
  observed_vs_truth.merge(o.observed_vs_truth);
  observed_vs_truth_in_view.merge(o.observed_vs_truth_in_view);
  drift_pairs += o.drift_pairs;
  drift_translation_sum_m += o.drift_translation_sum_m;
  drift_rotation_sum_deg += o.drift_rotation_sum_deg;
  drift16_pairs += o.drift16_pairs;
  drift16_translation_sum_m += o.drift16_translation_sum_m;
  drift16_rotation_sum_deg += o.drift16_rotation_sum_deg;
}

std::uint64_t DatasetStats::occupied() const {
  std::uint64_t n = 0;
  for (std::size_t c = 1; c < class_voxels.size(); ++c) n += class_voxels[c];
  return n;
}

double DatasetStats::unknown_fraction() const { return ratio(unknown, voxels); }
double DatasetStats::empty_fraction_of_known() const { return ratio(class_voxels[0], known()); }
double DatasetStats::class_share_of_occupied(int c) const {
  return ratio(class_voxels[static_cast<std::size_t>(c)], occupied());
}
double DatasetStats::in_view_fraction() const { return ratio(in_view, masked_voxels); }
double DatasetStats::known_fraction_in_view() const { return ratio(in_view_known, in_view); }
double DatasetStats::mean_translation_m() const {
  return motion_pairs == 0 ? kNaN : translation_sum_m / static_cast<double>(motion_pairs);
}
double DatasetStats::mean_rotation_deg() const {
  return motion_pairs == 0 ? kNaN : rotation_sum_deg / static_cast<double>(motion_pairs);
}

std::vector<std::string> DatasetStats::classes_missing() const {
  std::vector<std::string> out;
  for (int c = 1; c < classes; ++c) {
    if (class_voxels[static_cast<std::size_t>(c)] == 0) out.emplace_back(class_entry(c).name);
  }
  return out;
}

namespace {

double angle_deg(const Eigen::Matrix3d& r) {
  const double cosang = std::clamp((r.trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(cosang) * 180.0 / std::numbers::pi;
}

// The error of the believed motion from frame a to frame b against the true one.
void add_drift(const Frame& a, const Frame& b, std::uint64_t& pairs, double& t_sum, double& r_sum) {
  const Eigen::Matrix4d rel_true =
      rigid_inverse(to_eigen(a.cam_to_world)) * to_eigen(b.cam_to_world);
  const Eigen::Matrix4d rel_obs =
      rigid_inverse(to_eigen(observed_cam_to_world(a))) * to_eigen(observed_cam_to_world(b));
  const Eigen::Matrix4d err = rigid_inverse(rel_true) * rel_obs;
  t_sum += err.topRightCorner<3, 1>().norm();
  r_sum += angle_deg(err.topLeftCorner<3, 3>());
  ++pairs;
}

}  // namespace

DatasetStats compute_stats(const Sequence& seq) {
  DatasetStats s;
  s.sequences = 1;
  s.classes = class_count(seq);
  s.observed_vs_truth = Confusion(s.classes);
  s.observed_vs_truth_in_view = Confusion(s.classes);
  for (std::size_t t = 0; t < seq.frames.size(); ++t) {
    const Frame& f = seq.frames[t];
    ++s.frames;
    s.voxels += f.labels.size();
    std::array<std::uint64_t, 256> hist{};
    for (const std::uint8_t v : f.labels) ++hist[v];
    for (std::size_t c = 0; c < s.class_voxels.size(); ++c) s.class_voxels[c] += hist[c];
    s.unknown += hist[kUnknown];
    if (!f.in_view.empty()) {
      ++s.masked_frames;
      s.masked_voxels += f.in_view.size();
      for (std::size_t i = 0; i < f.in_view.size(); ++i) {
        if (f.in_view[i] == 0) continue;
        ++s.in_view;
        if (f.labels[i] != kUnknown) ++s.in_view_known;
      }
    }
    if (!f.observed.empty()) {
      ++s.observed_frames;
      s.observed_voxels += f.observed.size();
      for (const std::uint8_t v : f.observed) s.observed_known += v != kUnknown ? 1 : 0;
      s.observed_vs_truth.add(f.labels, f.observed);
      if (!f.in_view.empty()) s.observed_vs_truth_in_view.add(f.labels, f.observed, f.in_view);
    }
    if (f.observed_cam_to_world && t > 0) {
      add_drift(seq.frames[t - 1], f, s.drift_pairs, s.drift_translation_sum_m,
                s.drift_rotation_sum_deg);
      if (t >= 16) {
        add_drift(seq.frames[t - 16], f, s.drift16_pairs, s.drift16_translation_sum_m,
                  s.drift16_rotation_sum_deg);
      }
    }
    if (t > 0) {
      const Eigen::Matrix4d a = to_eigen(seq.frames[t - 1].cam_to_world);
      const Eigen::Matrix4d b = to_eigen(f.cam_to_world);
      s.translation_sum_m += (b.topRightCorner<3, 1>() - a.topRightCorner<3, 1>()).norm();
      const Eigen::Matrix3d rel = a.topLeftCorner<3, 3>().transpose() * b.topLeftCorner<3, 3>();
      const double cosang = std::clamp((rel.trace() - 1.0) / 2.0, -1.0, 1.0);
      s.rotation_sum_deg += std::acos(cosang) * 180.0 / std::numbers::pi;
      ++s.motion_pairs;
    }
  }
  return s;
}

DatasetStats compute_stats_files(const std::vector<std::filesystem::path>& files, int threads) {
  std::vector<DatasetStats> parts(files.size());
  detail::parallel_for(files.size(), threads,
                       [&](std::size_t i) { parts[i] = compute_stats(read_sequence(files[i])); });
  DatasetStats total;
  for (const auto& p : parts) total.merge(p);
  return total;
}

nlohmann::json to_json(const DatasetStats& s) {
  nlohmann::json j;
  j["sequences"] = s.sequences;
  j["frames"] = s.frames;
  j["voxels"] = s.voxels;
  j["unknown_fraction"] = num_or_null(s.unknown_fraction());
  j["empty_fraction_of_known"] = num_or_null(s.empty_fraction_of_known());
  j["occupied_fraction_of_known"] = num_or_null(ratio(s.occupied(), s.known()));
  auto share = nlohmann::json::object();
  for (int c = 1; c < s.classes; ++c) {
    share[std::string(class_entry(c).name)] = num_or_null(s.class_share_of_occupied(c));
  }
  j["class_share_of_occupied"] = share;
  j["classes_missing"] = s.classes_missing();
  if (s.masked_frames > 0) {
    j["in_view"] = {{"frames_with_mask", s.masked_frames},
                    {"in_view_fraction", num_or_null(s.in_view_fraction())},
                    {"known_fraction_in_view", num_or_null(s.known_fraction_in_view())}};
  } else {
    j["in_view"] = nullptr;
  }
  j["mean_translation_m"] = num_or_null(s.mean_translation_m());
  j["mean_rotation_deg"] = num_or_null(s.mean_rotation_deg());
  if (s.observed_frames > 0) {
    const Scores whole = score(s.observed_vs_truth);
    const Scores view = score(s.observed_vs_truth_in_view);
    j["observation"] = {{"frames", s.observed_frames},
                        {"known_fraction", num_or_null(ratio(s.observed_known, s.observed_voxels))},
                        {"iou", num_or_null(whole.iou)},
                        {"miou", num_or_null(whole.miou)},
                        {"iou_in_view", num_or_null(view.iou)},
                        {"miou_in_view", num_or_null(view.miou)}};
  } else {
    j["observation"] = nullptr;
  }
  if (s.drift_pairs > 0) {
    const auto mean = [](double sum, std::uint64_t n) {
      return n == 0 ? kNaN : sum / static_cast<double>(n);
    };
    j["odometry_drift"] = {
        {"per_frame_translation_m", num_or_null(mean(s.drift_translation_sum_m, s.drift_pairs))},
        {"per_frame_rotation_deg", num_or_null(mean(s.drift_rotation_sum_deg, s.drift_pairs))},
        {"over_16_frames_translation_m",
         num_or_null(mean(s.drift16_translation_sum_m, s.drift16_pairs))},
        {"over_16_frames_rotation_deg",
         num_or_null(mean(s.drift16_rotation_sum_deg, s.drift16_pairs))}};
  } else {
    j["odometry_drift"] = nullptr;
  }
  j["units"] =
      "fractions (0..1); translation in metres, rotation in degrees, per consecutive frame pair";
  return j;
}

std::string to_markdown(const std::vector<std::pair<std::string, DatasetStats>>& columns) {
  std::string head = "| |", sep = "|---|";
  for (const auto& [name, st] : columns) {
    head += fmt::format(" {} |", name);
    sep += "---:|";
  }
  head += " Occ-ScanNet (real) |";
  sep += "---:|";
  std::string out = fmt::format("{}\n{}\n", head, sep);
  auto row = [&](const std::string& label, auto value, const std::string& real) {
    std::string line = fmt::format("| {} |", label);
    for (const auto& col : columns) line += fmt::format(" {} |", value(col.second));
    out += fmt::format("{} {} |\n", line, real);
  };
  row(
      "sequences", [](const DatasetStats& s) { return std::to_string(s.sequences); }, "-");
  row(
      "frames", [](const DatasetStats& s) { return std::to_string(s.frames); }, "-");
  row(
      "unknown % of all voxels", [](const DatasetStats& s) { return pct(s.unknown_fraction()); },
      pct(RealStats::unknown_fraction));
  row(
      "empty % of known", [](const DatasetStats& s) { return pct(s.empty_fraction_of_known()); },
      pct(RealStats::empty_fraction_of_known));
  int classes = kNumClasses;
  for (const auto& col : columns) classes = std::max(classes, col.second.classes);
  for (int c = 1; c < classes; ++c) {
    row(
        fmt::format("{} % of occupied", class_entry(c).name),
        [c](const DatasetStats& s) {
          return c < s.classes ? pct(s.class_share_of_occupied(c)) : std::string("-");
        },
        c <= kNumSemantic ? pct(RealStats::class_share[static_cast<std::size_t>(c - 1)])
                          : std::string("-"));
  }
  row(
      "in view % of voxels (masked frames)",
      [](const DatasetStats& s) { return pct(s.in_view_fraction()); }, "-");
  row(
      "known % of in-view voxels",
      [](const DatasetStats& s) { return pct(s.known_fraction_in_view()); }, "-");
  row(
      "mean camera translation per frame (m)",
      [](const DatasetStats& s) {
        const double v = s.mean_translation_m();
        return std::isnan(v) ? std::string("-") : fmt::format("{:.3f}", v);
      },
      "-");
  row(
      "mean camera rotation per frame (deg)",
      [](const DatasetStats& s) {
        const double v = s.mean_rotation_deg();
        return std::isnan(v) ? std::string("-") : fmt::format("{:.2f}", v);
      },
      "-");
  bool any_obs = false, any_drift = false;
  for (const auto& col : columns) {
    any_obs = any_obs || col.second.observed_frames > 0;
    any_drift = any_drift || col.second.drift_pairs > 0;
  }
  const auto obs_row = [&](const std::string& label, auto pick) {
    row(
        label,
        [pick](const DatasetStats& s) {
          if (s.observed_frames == 0) return std::string("-");
          return pct(pick(s));
        },
        "-");
  };
  if (any_obs) {
    obs_row("observation IoU vs ground truth",
            [](const DatasetStats& s) { return score(s.observed_vs_truth).iou; });
    obs_row("observation mIoU vs ground truth",
            [](const DatasetStats& s) { return score(s.observed_vs_truth).miou; });
    obs_row("observation IoU in view",
            [](const DatasetStats& s) { return score(s.observed_vs_truth_in_view).iou; });
    obs_row("observation mIoU in view",
            [](const DatasetStats& s) { return score(s.observed_vs_truth_in_view).miou; });
    obs_row("observation known % of voxels",
            [](const DatasetStats& s) { return ratio(s.observed_known, s.observed_voxels); });
  }
  if (any_drift) {
    // Mean error over `pairs` frame pairs, "-" for none.
    const auto drift = [](std::uint64_t pairs, double t_sum, double r_sum) {
      if (pairs == 0) return std::string("-");
      const double n = static_cast<double>(pairs);
      return fmt::format("{:.4f} / {:.3f}", t_sum / n, r_sum / n);
    };
    row(
        "odometry drift per frame (m / deg)",
        [&](const DatasetStats& s) {
          return drift(s.drift_pairs, s.drift_translation_sum_m, s.drift_rotation_sum_deg);
        },
        "-");
    row(
        "odometry drift over 16 frames (m / deg)",
        [&](const DatasetStats& s) {
          return drift(s.drift16_pairs, s.drift16_translation_sum_m, s.drift16_rotation_sum_deg);
        },
        "-");
  }
  row(
      "classes missing",
      [](const DatasetStats& s) {
        const auto m = s.classes_missing();
        return m.empty() ? std::string("none") : fmt::format("{}", fmt::join(m, ", "));
      },
      "none");
  return out;
}

}  // namespace occwm::eval
