#include "occwm/synth/local_grid.h"

#include <cmath>

namespace occwm::synth {

Eigen::Matrix4d grid_pose(const CameraPose& pose, const GridPlacement& gp, double voxel) {
  const GridSpec spec;
  const double ex = spec.dims[0] * voxel, ey = spec.dims[1] * voxel;
  Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
  const Eigen::Vector2d h = pose.heading();
  const Eigen::Vector2d cam(pose.position.x(), pose.position.y());
  const double z0 = -gp.below_floor * voxel;
  if (!gp.yaw_aligned) {
    const Eigen::Vector2d c = cam + h * gp.ahead;
    t(0, 3) = std::round((c.x() - 0.5 * ex) / voxel) * voxel;
    t(1, 3) = std::round((c.y() - 0.5 * ey) / voxel) * voxel;
    t(2, 3) = z0;
    return t;
  }
  const Eigen::Vector2d left(-h.y(), h.x());
  const Eigen::Vector2d o = cam + h * (gp.ahead - 0.5 * ex) - left * (0.5 * ey);
  t(0, 0) = h.x();
  t(1, 0) = h.y();
  t(0, 1) = left.x();
  t(1, 1) = left.y();
  t(0, 3) = o.x();
  t(1, 3) = o.y();
  t(2, 3) = z0;
  return t;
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
  // Labels.
  if (!gp.yaw_aligned) {
    const int oi = static_cast<int>(std::lround(tg.x() / v)) - observed.base[0];
    const int oj = static_cast<int>(std::lround(tg.y() / v)) - observed.base[1];
    const int ok = static_cast<int>(std::lround(tg.z() / v)) - observed.base[2];
    for (int i = 0; i < spec.dims[0]; ++i) {
      for (int j = 0; j < spec.dims[1]; ++j) {
        for (int kk = 0; kk < spec.dims[2]; ++kk) {
          out.labels[spec.index(i, j, kk)] = observed.get(oi + i, oj + j, ok + kk);
        }
      }
    }
  } else {
    for (int i = 0; i < spec.dims[0]; ++i) {
      for (int j = 0; j < spec.dims[1]; ++j) {
        for (int kk = 0; kk < spec.dims[2]; ++kk) {
          const Eigen::Vector3d w = rg * (Eigen::Vector3d(i + 0.5, j + 0.5, kk + 0.5) * v) + tg;
          const auto g = observed.voxel_of(w);
          out.labels[spec.index(i, j, kk)] = observed.get(g[0], g[1], g[2]);
        }
      }
    }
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
