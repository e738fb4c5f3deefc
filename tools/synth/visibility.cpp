#include "occwm/synth/visibility.h"

#include <cmath>
#include <limits>
#include <numbers>

namespace occwm::synth {
namespace {

// Walks one ray through the volume (voxels in order, Amanatides-Woo) up to the first occupied
// voxel, max_range or the volume's edge, and marks what it observed in `seen`. The hit's
// surface normal is taken as the face the ray entered through; a hit at incidence steeper than
// acos(min_cos) returns no depth, so the surface stays unobserved and, unless keep_free, so
// does the free space in front of it.
void cast(const LabelVolume& world, std::vector<std::uint8_t>& seen, const Eigen::Vector3d& o,
          const Eigen::Vector3d& d, double max_range, double min_cos, bool keep_free,
          std::vector<std::size_t>& trail) {
  const double inv_v = 1.0 / world.voxel;
  // Ray in voxel units relative to the volume's first voxel.
  const Eigen::Vector3d g(o.x() * inv_v - world.base[0], o.y() * inv_v - world.base[1],
                          o.z() * inv_v - world.base[2]);
  int idx[3] = {static_cast<int>(std::floor(g.x())), static_cast<int>(std::floor(g.y())),
                static_cast<int>(std::floor(g.z()))};
  int step[3];
  double t_max[3], t_delta[3];
  const double inf = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    const double da = d[a];
    if (da > 0) {
      step[a] = 1;
      t_delta[a] = 1.0 / da;
      t_max[a] = (idx[a] + 1 - g[a]) / da;
    } else if (da < 0) {
      step[a] = -1;
      t_delta[a] = -1.0 / da;
      t_max[a] = (idx[a] - g[a]) / da;
    } else {
      step[a] = 0;
      t_delta[a] = inf;
      t_max[a] = inf;
    }
  }
  const double range = max_range * inv_v;
  trail.clear();
  int entry_axis = -1;
  const auto commit = [&] {
    for (std::size_t v : trail) seen[v] = 1;
  };
  for (;;) {
    if (!world.contains(idx[0], idx[1], idx[2])) return commit();
    const std::size_t vi = world.index(idx[0], idx[1], idx[2]);
    if (world.labels[vi] != kEmpty) {
      const bool returns = entry_axis < 0 || std::abs(d[entry_axis]) >= min_cos;
      if (returns) trail.push_back(vi);
      if (returns || keep_free) commit();
      return;
    }
    trail.push_back(vi);
    const int a =
        t_max[0] < t_max[1] ? (t_max[0] < t_max[2] ? 0 : 2) : (t_max[1] < t_max[2] ? 1 : 2);
    if (t_max[a] > range) return commit();
    idx[a] += step[a];
    t_max[a] += t_delta[a];
    entry_axis = a;
  }
}

}  // namespace

LabelVolume observe(const LabelVolume& world, const std::vector<CameraPose>& poses,
                    const Intrinsics& k, const VisibilityOptions& opts) {
  std::vector<std::uint8_t> seen(world.count(), 0);
  std::vector<std::size_t> trail;
  const double min_cos = std::cos(opts.max_incidence_deg * std::numbers::pi / 180.0);
  const double sx = static_cast<double>(k.width) / opts.rays_x;
  const double sy = static_cast<double>(k.height) / opts.rays_y;
  for (const CameraPose& pose : poses) {
    const Eigen::Matrix3d r = pose.rotation();
    for (int v = 0; v < opts.rays_y; ++v) {
      const double py = (v + 0.5) * sy - 0.5;
      for (int u = 0; u < opts.rays_x; ++u) {
        const double px = (u + 0.5) * sx - 0.5;
        const Eigen::Vector3d dc((px - static_cast<double>(k.cx)) / static_cast<double>(k.fx),
                                 (py - static_cast<double>(k.cy)) / static_cast<double>(k.fy), 1.0);
        cast(world, seen, pose.position, (r * dc).normalized(), opts.max_range, min_cos,
             opts.grazing_keeps_free, trail);
      }
    }
  }
  LabelVolume out(world.dims, world.base, kUnknown);
  for (std::size_t i = 0; i < seen.size(); ++i) {
    if (seen[i]) out.labels[i] = world.labels[i];
  }
  return out;
}

}  // namespace occwm::synth
