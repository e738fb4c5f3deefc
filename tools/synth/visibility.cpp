#include "occwm/synth/visibility.h"

#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace occwm::synth {
namespace {

// observe() works on a copy of the world labels (all < 128) and marks observed voxels in the
// top bit: one array touched per step instead of two.
constexpr std::uint8_t kSeenBit = 0x80;
constexpr std::uint8_t kLabelBits = 0x7F;

// One ray's traversal state (Amanatides-Woo) in voxel units of the volume.
struct Ray {
  int idx[3] = {0, 0, 0};  // current voxel
  int step[3] = {0, 0, 0};
  double t_max[3] = {0, 0, 0};    // ray parameter (voxels) at the next face along each axis
  double t_delta[3] = {0, 0, 0};  // ray parameter per voxel along each axis
  double range = 0.0;             // ray length in voxels
};

Ray start_ray(const LabelVolume& world, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
              double max_range) {
  const double inv_v = 1.0 / world.voxel;
  // Ray in voxel units relative to the volume's first voxel.
  const Eigen::Vector3d g(o.x() * inv_v - world.base[0], o.y() * inv_v - world.base[1],
                          o.z() * inv_v - world.base[2]);
  Ray r;
  const double inf = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    r.idx[a] = static_cast<int>(std::floor(g[a]));
    const double da = d[a];
    if (da > 0) {
      r.step[a] = 1;
      r.t_delta[a] = 1.0 / da;
      r.t_max[a] = (r.idx[a] + 1 - g[a]) / da;
    } else if (da < 0) {
      r.step[a] = -1;
      r.t_delta[a] = -1.0 / da;
      r.t_max[a] = (r.idx[a] - g[a]) / da;
    } else {
      r.step[a] = 0;
      r.t_delta[a] = inf;
      r.t_max[a] = inf;
    }
  }
  r.range = max_range * inv_v;
  return r;
}

// The axis of the next voxel face a ray crosses.
int next_axis(const double* t) {
  return t[0] < t[1] ? (t[0] < t[2] ? 0 : 2) : (t[1] < t[2] ? 1 : 2);
}

// The common case (no incidence dropout, or dropout that keeps the free space): every voxel
// the ray passes is marked at once; the hit voxel only when it returns (incidence within
// acos(min_cos); its normal is taken as the face the ray entered through). Linear indices and
// per-axis countdowns to the volume's faces replace the per-step bounds check and index
// arithmetic of cast_trail().
void cast_marking(const LabelVolume& world, std::uint8_t* work, const Eigen::Vector3d& o,
                  const Eigen::Vector3d& d, double max_range, double min_cos) {
  const Ray r = start_ray(world, o, d, max_range);
  if (!world.contains(r.idx[0], r.idx[1], r.idx[2])) return;
  const std::ptrdiff_t sy = world.dims[2];
  const std::ptrdiff_t sx = static_cast<std::ptrdiff_t>(world.dims[1]) * sy;
  const std::ptrdiff_t step_x = r.step[0] * sx, step_y = r.step[1] * sy, step_z = r.step[2];
  // Steps left along each axis before the ray leaves the volume.
  const auto left_of = [&](int a) {
    return r.step[a] > 0 ? world.dims[a] - 1 - r.idx[a] : (r.step[a] < 0 ? r.idx[a] : 0);
  };
  int left_x = left_of(0), left_y = left_of(1), left_z = left_of(2);
  double tx = r.t_max[0], ty = r.t_max[1], tz = r.t_max[2];
  const double dx = r.t_delta[0], dy = r.t_delta[1], dz = r.t_delta[2];
  std::ptrdiff_t vi = static_cast<std::ptrdiff_t>(world.index(r.idx[0], r.idx[1], r.idx[2]));
  int entry_axis = -1;
  for (;;) {
    if ((work[vi] & kLabelBits) != kEmpty) {
      if (entry_axis < 0 || std::abs(d[entry_axis]) >= min_cos) work[vi] |= kSeenBit;
      return;
    }
    work[vi] |= kSeenBit;
    // Same choice as next_axis(): x if tx < ty and tx < tz, else y if ty < tz, else z.
    const bool x_lt_y = tx < ty;
    const int mx = static_cast<int>(x_lt_y & (tx < tz));
    const int my = static_cast<int>(!x_lt_y & (ty < tz));
    const int mz = 1 - mx - my;
    const double t_next = mx ? tx : (my ? ty : tz);
    if (t_next > r.range) return;
    left_x -= mx;
    left_y -= my;
    left_z -= mz;
    if ((left_x | left_y | left_z) < 0) return;
    vi += (mx ? step_x : 0) + (my ? step_y : 0) + (mz ? step_z : 0);
    tx += mx ? dx : 0.0;
    ty += my ? dy : 0.0;
    tz += mz ? dz : 0.0;
    entry_axis = my + 2 * mz;
  }
}

// With dropout that also drops the free space in front of a grazing hit: the voxels are
// collected and committed only when the ray ends without such a hit.
void cast_trail(const LabelVolume& world, std::vector<std::uint8_t>& work, const Eigen::Vector3d& o,
                const Eigen::Vector3d& d, double max_range, double min_cos,
                std::vector<std::size_t>& trail) {
  Ray r = start_ray(world, o, d, max_range);
  trail.clear();
  int entry_axis = -1;
  const auto commit = [&] {
    for (std::size_t v : trail) work[v] |= kSeenBit;
  };
  for (;;) {
    if (!world.contains(r.idx[0], r.idx[1], r.idx[2])) return commit();
    const std::size_t vi = world.index(r.idx[0], r.idx[1], r.idx[2]);
    if (world.labels[vi] != kEmpty) {
      if (entry_axis < 0 || std::abs(d[entry_axis]) >= min_cos) {
        trail.push_back(vi);
        commit();
      }
      return;
    }
    trail.push_back(vi);
    const int a = next_axis(r.t_max);
    if (r.t_max[a] > r.range) return commit();
    r.idx[a] += r.step[a];
    r.t_max[a] += r.t_delta[a];
    entry_axis = a;
  }
}

}  // namespace

LabelVolume observe(const LabelVolume& world, const std::vector<CameraPose>& poses,
                    const Intrinsics& k, const VisibilityOptions& opts) {
  std::vector<std::uint8_t> work = world.labels;
  for (std::uint8_t v : work) {
    if (v & kSeenBit) throw std::invalid_argument("synth: observe() needs world labels below 128");
  }
  std::vector<std::size_t> trail;
  const double min_cos = std::cos(opts.max_incidence_deg * std::numbers::pi / 180.0);
  const bool marking = opts.grazing_keeps_free || opts.max_incidence_deg >= 90.0;
  std::vector<Eigen::Vector3d> dirs;
  for (const CameraPose& pose : poses) {
    ray_directions(pose, k, opts.rays_x, opts.rays_y, dirs);
    if (marking) {
      for (const Eigen::Vector3d& d : dirs) {
        cast_marking(world, work.data(), pose.position, d, opts.max_range, min_cos);
      }
    } else {
      for (const Eigen::Vector3d& d : dirs) {
        cast_trail(world, work, pose.position, d, opts.max_range, min_cos, trail);
      }
    }
  }
  LabelVolume out(world.dims, world.base, kUnknown, world.voxel);
  for (std::size_t i = 0; i < work.size(); ++i) {
    if (work[i] & kSeenBit) out.labels[i] = static_cast<std::uint8_t>(work[i] & kLabelBits);
  }
  return out;
}

void ray_directions(const CameraPose& pose, const Intrinsics& k, int rays_x, int rays_y,
                    std::vector<Eigen::Vector3d>& dirs) {
  const double sx = static_cast<double>(k.width) / rays_x;
  const double sy = static_cast<double>(k.height) / rays_y;
  dirs.resize(static_cast<std::size_t>(rays_x) * static_cast<std::size_t>(rays_y));
  const Eigen::Matrix3d r = pose.rotation();
  std::size_t q = 0;
  for (int v = 0; v < rays_y; ++v) {
    const double py = (v + 0.5) * sy - 0.5;
    for (int u = 0; u < rays_x; ++u) {
      const double px = (u + 0.5) * sx - 0.5;
      const Eigen::Vector3d dc((px - static_cast<double>(k.cx)) / static_cast<double>(k.fx),
                               (py - static_cast<double>(k.cy)) / static_cast<double>(k.fy), 1.0);
      dirs[q++] = (r * dc).normalized();
    }
  }
}

RayHit first_hit(const LabelVolume& world, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                 double max_range) {
  Ray r = start_ray(world, o, d, max_range);
  double t_enter = 0.0;  // voxels
  for (;;) {
    if (!world.contains(r.idx[0], r.idx[1], r.idx[2])) return {};
    const std::uint8_t v = world.labels[world.index(r.idx[0], r.idx[1], r.idx[2])];
    if (v != kEmpty && v != kUnknown) return {true, t_enter * world.voxel, v};
    const int a = next_axis(r.t_max);
    if (r.t_max[a] > r.range) return {};
    t_enter = r.t_max[a];
    r.idx[a] += r.step[a];
    r.t_max[a] += r.t_delta[a];
  }
}

void mark_free(LabelVolume& out, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
               double t_stop) {
  if (!(t_stop > 0.0)) return;
  Ray r = start_ray(out, o, d, t_stop);
  for (;;) {
    if (!out.contains(r.idx[0], r.idx[1], r.idx[2])) return;
    std::uint8_t& v = out.labels[out.index(r.idx[0], r.idx[1], r.idx[2])];
    if (v == kUnknown) v = kEmpty;
    const int a = next_axis(r.t_max);
    if (r.t_max[a] > r.range) return;
    r.idx[a] += r.step[a];
    r.t_max[a] += r.t_delta[a];
  }
}

}  // namespace occwm::synth
