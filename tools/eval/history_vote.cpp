#include "occwm/eval/history_vote.h"

#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include "occwm/classes.h"

namespace occwm::eval {
namespace {

// Codes: the classes 0..classes-1, then unknown and outside (the runtime's 12, 13 for 12 classes).
constexpr int kCodes = kMaxClasses + 2;

// inv(a) b for rigid a, in double, in the runtime's order (engine/pose.cpp).
void relative(const Mat4& af, const Mat4& bf, double out[16]) {
  double a[16], b[16];
  for (int i = 0; i < 16; ++i) {
    a[i] = static_cast<double>(af[static_cast<std::size_t>(i)]);
    b[i] = static_cast<double>(bf[static_cast<std::size_t>(i)]);
  }
  double inv[16] = {};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) inv[i * 4 + j] = a[j * 4 + i];
    inv[i * 4 + 3] = -(a[0 * 4 + i] * a[3] + a[1 * 4 + i] * a[7] + a[2 * 4 + i] * a[11]);
  }
  inv[15] = 1.0;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      double s = 0.0;
      for (int k = 0; k < 4; ++k) s += inv[i * 4 + k] * b[k * 4 + j];
      out[i * 4 + j] = s;
    }
}

long clamp_index(double v, int n) {
  const double lo = -2.0, hi = static_cast<double>(n) + 1.0;
  return static_cast<long>(v > lo ? (v < hi ? v : hi) : lo);
}

int code_at(const std::uint8_t* labels, const int n[3], int classes, long x, long y, long z) {
  if (x < 0 || y < 0 || z < 0 || x >= n[0] || y >= n[1] || z >= n[2]) return classes + 1;
  const std::uint8_t v = labels[(x * n[1] + y) * n[2] + z];
  return v == kUnknown ? classes : v;
}

// acc[k] += float(the trilinear code histogram of one source at q)[k].
void add_histogram(const std::uint8_t* labels, const int n[3], int classes, const double q[3],
                   double acc[kCodes]) {
  long u0[3];
  double w1[3];
  for (int a = 0; a < 3; ++a) {
    const double u = q[a] - 0.5;
    const double f = std::floor(u);
    u0[a] = clamp_index(f, n[a]);
    w1[a] = u - f;
  }
  double hist[kCodes] = {};
  int codes[8];
  int c = 0;
  for (int dx = 0; dx < 2; ++dx)
    for (int dy = 0; dy < 2; ++dy)
      for (int dz = 0; dz < 2; ++dz, ++c) {
        const double wt =
            ((dx ? w1[0] : 1.0 - w1[0]) * (dy ? w1[1] : 1.0 - w1[1])) * (dz ? w1[2] : 1.0 - w1[2]);
        const int k = code_at(labels, n, classes, u0[0] + dx, u0[1] + dy, u0[2] + dz);
        bool seen = false;
        for (int i = 0; i < c; ++i) seen = seen || codes[i] == k;
        hist[k] = seen ? hist[k] + wt : wt;
        codes[c] = k;
      }
  for (int i = 0; i < 8; ++i) {
    const int k = codes[i];
    bool first = true;
    for (int j = 0; j < i; ++j) first = first && codes[j] != k;
    if (first) acc[k] += static_cast<double>(static_cast<float>(hist[k]));
  }
}

}  // namespace

HistoryVoteForecaster::HistoryVoteForecaster(HistoryVoteOptions opts) : opts_(opts) {
  if (opts_.history < 1) throw std::invalid_argument("history-vote: history must be >= 1");
}

void HistoryVoteForecaster::use_classes(const std::vector<ClassInfo>& classes) {
  classes_ = class_count(classes);
}

void HistoryVoteForecaster::reset(const GridSpec& grid) {
  grid_ = grid;
  sources_.clear();
}

void HistoryVoteForecaster::observe(const Observation& obs) {
  if (obs.predicted) return;  // the vote fuses observations only
  if (obs.labels.size() != grid_.voxel_count()) {
    throw std::invalid_argument("history-vote: observation has " +
                                std::to_string(obs.labels.size()) + " voxels, expected " +
                                std::to_string(grid_.voxel_count()));
  }
  Source s;
  if (sources_.size() == static_cast<std::size_t>(opts_.history)) {
    s = std::move(sources_.back());  // reuse the oldest buffer
    sources_.pop_back();
  }
  s.labels.assign(obs.labels.begin(), obs.labels.end());
  s.grid_to_world = obs.pose.grid_to_world;
  sources_.push_front(std::move(s));
}

void HistoryVoteForecaster::forecast(const Pose& next, std::span<std::uint8_t> out) {
  if (sources_.empty()) throw std::logic_error("history-vote: forecast before any observation");
  if (out.size() != grid_.voxel_count()) {
    throw std::invalid_argument("history-vote: output has " + std::to_string(out.size()) +
                                " voxels, expected " + std::to_string(grid_.voxel_count()));
  }
  const int n[3] = {grid_.dims[0], grid_.dims[1], grid_.dims[2]};
  const double vs = static_cast<double>(grid_.voxel_size);
  struct Warp {
    double r[3][3];
    double t[3];
  };
  std::vector<Warp> warps(sources_.size());
  for (std::size_t s = 0; s < sources_.size(); ++s) {
    double m[16];
    relative(sources_[s].grid_to_world, next.grid_to_world, m);
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) warps[s].r[i][j] = m[i * 4 + j];
      warps[s].t[i] = m[i * 4 + 3] / vs;
    }
  }
  const auto count = static_cast<int>(sources_.size());
  for (int x = 0; x < n[0]; ++x)
    for (int y = 0; y < n[1]; ++y)
      for (int z = 0; z < n[2]; ++z) {
        const double cx = x + 0.5, cy = y + 0.5, cz = z + 0.5;
        double acc[kCodes] = {};
        for (int s = 0; s < count; ++s) {
          const Warp& w = warps[static_cast<std::size_t>(s)];
          double q[3];
          for (int a = 0; a < 3; ++a)
            q[a] = ((w.r[a][0] * cx + w.r[a][1] * cy) + w.t[a]) + w.r[a][2] * cz;
          add_histogram(sources_[static_cast<std::size_t>(s)].labels.data(), n, classes_, q, acc);
        }
        float p[kMaxClasses];
        bool known = false;
        for (int c = 0; c < classes_; ++c) {
          p[c] = static_cast<float>(count == 1 ? acc[c] : acc[c] / count);
          known = known || p[c] > 0.0f;
        }
        p[0] = p[0] * opts_.empty_scale;
        int best = 0;
        for (int c = 1; c < classes_; ++c)
          if (p[c] > p[best]) best = c;
        out[grid_.index(x, y, z)] = known ? static_cast<std::uint8_t>(best) : kEmpty;
      }
}

}  // namespace occwm::eval
