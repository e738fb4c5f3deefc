#include "occwm/eval/stats.h"
#include "occwm/geometry_eigen.h"

#include <fmt/format.h>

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
  sequences += o.sequences;
  frames += o.frames;
  voxels += o.voxels;
  for (std::size_t c = 0; c < class_voxels.size(); ++c) class_voxels[c] += o.class_voxels[c];
  unknown += o.unknown;
  masked_frames += o.masked_frames;
  masked_voxels += o.masked_voxels;
  in_view += o.in_view;
  in_view_known += o.in_view_known;
  motion_pairs += o.motion_pairs;
  translation_sum_m += o.translation_sum_m;
  rotation_sum_deg += o.rotation_sum_deg;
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
  for (int c = 1; c < kNumClasses; ++c) {
    if (class_voxels[static_cast<std::size_t>(c)] == 0) {
      out.emplace_back(kClassTable[static_cast<std::size_t>(c)].name);
    }
  }
  return out;
}

DatasetStats compute_stats(const Sequence& seq) {
  DatasetStats s;
  s.sequences = 1;
  for (std::size_t t = 0; t < seq.frames.size(); ++t) {
    const Frame& f = seq.frames[t];
    ++s.frames;
    s.voxels += f.labels.size();
    std::array<std::uint64_t, 256> hist{};
    for (const std::uint8_t v : f.labels) ++hist[v];
    for (std::size_t c = 0; c < kNumClasses; ++c) s.class_voxels[c] += hist[c];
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
  for (int c = 1; c < kNumClasses; ++c) {
    share[std::string(kClassTable[static_cast<std::size_t>(c)].name)] =
        num_or_null(s.class_share_of_occupied(c));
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
  for (int c = 1; c < kNumClasses; ++c) {
    row(
        fmt::format("{} % of occupied", kClassTable[static_cast<std::size_t>(c)].name),
        [c](const DatasetStats& s) { return pct(s.class_share_of_occupied(c)); },
        pct(RealStats::class_share[static_cast<std::size_t>(c - 1)]));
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
