#include "occwm/synth/local_grid.h"
#include "occwm/geometry_eigen.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "occwm/classes.h"
#include "occwm/geometry.h"

namespace occwm::synth {
namespace {

// Fine voxels per output voxel along an axis; throws unless the output voxel is a whole
// multiple of the fine one.
int subdivision(double voxel, double fine) {
  const long n = std::lround(voxel / fine);
  if (n < 1 || n > 8 || std::abs(static_cast<double>(n) * fine - voxel) > 1e-6 * voxel) {
    throw std::invalid_argument("synth: local grid voxel " + std::to_string(voxel) +
                                " m is not a whole multiple (1..8) of the scene voxel " +
                                std::to_string(fine) + " m");
  }
  return static_cast<int>(n);
}

}  // namespace

std::uint8_t vote_label(std::span<const std::uint8_t> fine) {
  if (fine.empty()) return kUnknown;
  const std::uint8_t first = fine[0];
  bool same = true;
  for (std::uint8_t v : fine) same = same && v == first;
  if (same) return is_valid_label(first, kPerson + 1) ? first : kUnknown;
  int count[kPerson + 1] = {};
  for (std::uint8_t v : fine) {
    if (v <= kPerson) ++count[v];
  }
  std::uint8_t best = kEmpty;
  int best_count = 0;
  for (std::uint8_t c : kVoteOrder) {
    if (count[c] > best_count) {
      best = c;
      best_count = count[c];
    }
  }
  if (best_count > 0) return best;
  return count[kEmpty] > 0 ? kEmpty : kUnknown;
}

Eigen::Matrix4d grid_pose(const CameraPose& pose, const GridPlacement& gp, double voxel) {
  const GridSpec spec;
  const double ex = spec.dims[0] * voxel, ey = spec.dims[1] * voxel;
  Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
  const Eigen::Vector2d h = pose.heading();
  const Eigen::Vector2d cam(pose.position.x(), pose.position.y());
  const double drop = gp.below_floor * voxel;
  double z0 = -drop;
  if (!gp.shared_lattice) {
    // The highest voxel face plane of a lattice through the camera centre that lies at least
    // `drop` below the floor surface.
    const double cz = pose.position.z();
    z0 = cz - std::ceil((cz + drop) / voxel - 1e-9) * voxel;
  }
  if (!gp.yaw_aligned) {
    const Eigen::Vector2d c = cam + h * gp.ahead;
    t(0, 3) = c.x() - 0.5 * ex;
    t(1, 3) = c.y() - 0.5 * ey;
    if (gp.shared_lattice) {
      t(0, 3) = std::round(t(0, 3) / voxel) * voxel;
      t(1, 3) = std::round(t(1, 3) / voxel) * voxel;
    }
    t(2, 3) = z0;
  } else {
    const Eigen::Vector2d left(-h.y(), h.x());
    const Eigen::Vector2d o = cam + h * (gp.ahead - 0.5 * ex) - left * (0.5 * ey);
    t(0, 0) = h.x();
    t(1, 0) = h.y();
    t(0, 1) = left.x();
    t(1, 1) = left.y();
    t(0, 3) = o.x();
    t(1, 3) = o.y();
    t(2, 3) = z0;
  }
  // What the file stores (float) is what the labels are cut with.
  return to_eigen(from_eigen(t));
}

void voxelise_aligned(const LabelVolume& fine, const Eigen::Vector3d& origin, const GridSpec& spec,
                      std::span<std::uint8_t> out) {
  if (out.size() != spec.voxel_count()) throw std::invalid_argument("synth: output size mismatch");
  const double f = fine.voxel;
  const int n = subdivision(static_cast<double>(spec.voxel_size), f);
  // Per axis, the first fine voxel (volume index) whose centre lies at or after the grid's
  // minimum corner: output voxel i owns fine voxels m0 + n * i .. m0 + n * i + n - 1, the n
  // centres inside its half-open interval [origin + i * v, origin + (i + 1) * v).
  int m0[3];
  for (int a = 0; a < 3; ++a) {
    m0[a] = static_cast<int>(std::ceil(origin[a] / f - 0.5)) - fine.base[a];
  }
  const int nn = n * n;
  std::vector<const std::uint8_t*> cols(static_cast<std::size_t>(nn));
  std::vector<std::uint8_t> buf(static_cast<std::size_t>(nn * n));
  const int fz = fine.dims[2];
  for (int i = 0; i < spec.dims[0]; ++i) {
    for (int j = 0; j < spec.dims[1]; ++j) {
      for (int s = 0; s < n; ++s) {
        for (int q = 0; q < n; ++q) {
          const int x = m0[0] + n * i + s, y = m0[1] + n * j + q;
          const bool in = x >= 0 && y >= 0 && x < fine.dims[0] && y < fine.dims[1];
          cols[static_cast<std::size_t>(s * n + q)] =
              in ? fine.labels.data() + fine.index(x, y, 0) : nullptr;
        }
      }
      for (int k = 0; k < spec.dims[2]; ++k) {
        const int z = m0[2] + n * k;
        std::size_t b = 0;
        bool same = true;
        for (const std::uint8_t* c : cols) {
          for (int u = 0; u < n; ++u) {
            const int zz = z + u;
            buf[b] = c != nullptr && zz >= 0 && zz < fz ? c[zz] : kUnknown;
            same = same && buf[b] == buf[0];
            ++b;
          }
        }
        // Most output voxels own fine voxels of one label (all empty, all unknown).
        out[spec.index(i, j, k)] =
            same && is_valid_label(buf[0], kPerson + 1) ? buf[0] : vote_label(buf);
      }
    }
  }
}

void voxelise_sampled(const LabelVolume& fine, const Eigen::Matrix4d& grid_to_world,
                      const GridSpec& spec, std::span<std::uint8_t> out) {
  if (out.size() != spec.voxel_count()) throw std::invalid_argument("synth: output size mismatch");
  const double v = static_cast<double>(spec.voxel_size);
  const int n = subdivision(v, fine.voxel);
  const Eigen::Matrix3d r = grid_to_world.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = grid_to_world.topRightCorner<3, 1>();
  // World offsets of the n^3 sub-voxel centres from a voxel's minimum corner.
  std::vector<Eigen::Vector3d> sub;
  for (int s = 0; s < n; ++s)
    for (int q = 0; q < n; ++q)
      for (int u = 0; u < n; ++u)
        sub.push_back(r * (Eigen::Vector3d(s + 0.5, q + 0.5, u + 0.5) * (v / n)));
  std::vector<std::uint8_t> buf(sub.size());
  for (int i = 0; i < spec.dims[0]; ++i) {
    for (int j = 0; j < spec.dims[1]; ++j) {
      for (int k = 0; k < spec.dims[2]; ++k) {
        const Eigen::Vector3d corner = r * (Eigen::Vector3d(i, j, k) * v) + t;
        for (std::size_t q = 0; q < sub.size(); ++q) {
          const auto g = fine.voxel_of(corner + sub[q]);
          buf[q] = fine.get(g[0], g[1], g[2]);
        }
        out[spec.index(i, j, k)] = vote_label(buf);
      }
    }
  }
}

LocalGrid cut_local_grid(const LabelVolume& observed, const CameraPose& pose, const Intrinsics& k,
                         const GridPlacement& gp, const GridSpec& spec) {
  const double v = static_cast<double>(spec.voxel_size);
  LocalGrid out;
  out.grid_to_world = grid_pose(pose, gp, v);
  const std::size_t n = spec.voxel_count();
  out.labels.assign(n, kUnknown);
  out.in_view.assign(n, 0);
  const Eigen::Matrix3d rg = out.grid_to_world.topLeftCorner<3, 3>();
  const Eigen::Vector3d tg = out.grid_to_world.topRightCorner<3, 1>();
  if (!gp.yaw_aligned) {
    voxelise_aligned(observed, tg, spec, out.labels);
  } else {
    voxelise_sampled(observed, out.grid_to_world, spec, out.labels);
  }
  // In-view: camera coordinates are affine in (i, j, k).
  const Eigen::Matrix3d rc = pose.rotation().transpose();
  const Eigen::Vector3d c0 = rc * (rg * Eigen::Vector3d(0.5, 0.5, 0.5) * v + tg - pose.position);
  const Eigen::Vector3d ci = rc * rg.col(0) * v, cj = rc * rg.col(1) * v, ck = rc * rg.col(2) * v;
  const double fx = static_cast<double>(k.fx), fy = static_cast<double>(k.fy);
  const double cx = static_cast<double>(k.cx), cy = static_cast<double>(k.cy);
  const double w = k.width, h = k.height;
  for (int i = 0; i < spec.dims[0]; ++i) {
    for (int j = 0; j < spec.dims[1]; ++j) {
      const Eigen::Vector3d cij = c0 + ci * i + cj * j;
      for (int kk = 0; kk < spec.dims[2]; ++kk) {
        const Eigen::Vector3d p = cij + ck * kk;
        if (p.z() < gp.view_min_depth || p.z() > gp.view_max_depth) continue;
        // Pixel centres are integers; the image covers [-0.5, width - 0.5).
        const double u = fx * p.x() / p.z() + cx, vv = fy * p.y() / p.z() + cy;
        if (u >= -0.5 && u < w - 0.5 && vv >= -0.5 && vv < h - 0.5) {
          out.in_view[spec.index(i, j, kk)] = 1;
        }
      }
    }
  }
  return out;
}

}  // namespace occwm::synth
