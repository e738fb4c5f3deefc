#include "occwm/eval/motion.h"

#include <cmath>
#include <stdexcept>

#include <Eigen/Core>

#include "occwm/classes.h"
#include "occwm/geometry_eigen.h"

namespace occwm::eval {
namespace {

struct Blob {
  std::vector<Eigen::Vector3d> points;  // world centres of its voxels
  Eigen::Vector3d centroid{0, 0, 0};
};

// The 26-connected components of person voxels of one frame, in world coordinates.
std::vector<Blob> person_blobs(const GridSpec& g, std::span<const std::uint8_t> labels,
                               const Mat4& grid_to_world) {
  const Eigen::Matrix4d m = to_eigen(grid_to_world);
  const double s = static_cast<double>(g.voxel_size);
  const int nx = g.dims[0], ny = g.dims[1], nz = g.dims[2];
  std::vector<std::uint8_t> done(labels.size(), 0);
  std::vector<Blob> out;
  std::vector<std::array<int, 3>> stack;
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j)
      for (int k = 0; k < nz; ++k) {
        const std::size_t v = g.index(i, j, k);
        if (labels[v] != kPerson || done[v]) continue;
        Blob b;
        done[v] = 1;
        stack.push_back({i, j, k});
        while (!stack.empty()) {
          const auto c = stack.back();
          stack.pop_back();
          const Eigen::Vector4d p =
              m * Eigen::Vector4d((c[0] + 0.5) * s, (c[1] + 0.5) * s, (c[2] + 0.5) * s, 1.0);
          b.points.emplace_back(p.x(), p.y(), p.z());
          for (int a = -1; a <= 1; ++a)
            for (int bb = -1; bb <= 1; ++bb)
              for (int d = -1; d <= 1; ++d) {
                const int x = c[0] + a, y = c[1] + bb, z = c[2] + d;
                if (x < 0 || y < 0 || z < 0 || x >= nx || y >= ny || z >= nz) continue;
                const std::size_t w = g.index(x, y, z);
                if (labels[w] != kPerson || done[w]) continue;
                done[w] = 1;
                stack.push_back({x, y, z});
              }
        }
        for (const auto& p : b.points) b.centroid += p;
        b.centroid /= static_cast<double>(b.points.size());
        out.push_back(std::move(b));
      }
  return out;
}

}  // namespace

void MotionForecaster::use_classes(const std::vector<ClassInfo>& classes) {
  vote_.use_classes(classes);
}

void MotionForecaster::reset(const GridSpec& grid) {
  grid_ = grid;
  vote_.reset(grid);
  seen_ = 0;
}

void MotionForecaster::observe(const Observation& obs) {
  vote_.observe(obs);
  if (obs.predicted) return;  // moves what it observed, not its own forecasts
  std::swap(before_, last_);
  last_.labels.assign(obs.labels.begin(), obs.labels.end());
  last_.grid_to_world = obs.pose.grid_to_world;
  ++seen_;
}

void MotionForecaster::forecast(const Pose& next, std::span<std::uint8_t> out) {
  if (seen_ == 0) throw std::logic_error("motion: forecast before any observation");
  vote_.forecast(next, out);
  const std::vector<Blob> now = person_blobs(grid_, last_.labels, last_.grid_to_world);
  if (now.empty()) return;
  std::vector<Blob> prev;
  if (seen_ >= 2) prev = person_blobs(grid_, before_.labels, before_.grid_to_world);
  const Eigen::Matrix4d to_next = rigid_inverse(to_eigen(next.grid_to_world));
  const double s = static_cast<double>(grid_.voxel_size);
  for (const Blob& b : now) {
    Eigen::Vector3d shift(0, 0, 0);
    double best = 1.0;
    for (const Blob& p : prev) {
      const double d = (b.centroid - p.centroid).norm();
      if (d < best) {
        best = d;
        shift = b.centroid - p.centroid;
      }
    }
    shift.z() = 0.0;  // people walk on the floor
    for (const Eigen::Vector3d& w : b.points) {
      const Eigen::Vector4d q =
          to_next * Eigen::Vector4d(w.x() + shift.x(), w.y() + shift.y(), w.z(), 1.0);
      const double fx = std::floor(q.x() / s), fy = std::floor(q.y() / s),
                   fz = std::floor(q.z() / s);
      if (fx < 0 || fy < 0 || fz < 0 || fx >= grid_.dims[0] || fy >= grid_.dims[1] ||
          fz >= grid_.dims[2]) {
        continue;
      }
      out[grid_.index(static_cast<int>(fx), static_cast<int>(fy), static_cast<int>(fz))] = kPerson;
    }
  }
}

}  // namespace occwm::eval
