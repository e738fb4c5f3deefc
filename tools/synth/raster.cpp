#include "occwm/synth/raster.h"

#include <algorithm>
#include <cmath>

namespace occwm::synth {

void rasterise_part(LabelVolume& vol, const Part& part) {
  const double min_half = 0.5 * vol.voxel + 1e-4;
  const double hx = std::max(part.half.x(), min_half), hy = std::max(part.half.y(), min_half);
  const double hz = std::max(part.half.z(), min_half);
  const bool cyl = part.shape == Part::Shape::Cylinder;
  const double c = std::cos(part.yaw), s = std::sin(part.yaw);
  const double ex = cyl ? hx : std::abs(c) * hx + std::abs(s) * hy;
  const double ey = cyl ? hx : std::abs(s) * hx + std::abs(c) * hy;
  const Eigen::Vector3d lo = part.centre - Eigen::Vector3d(ex, ey, hz);
  const Eigen::Vector3d hi = part.centre + Eigen::Vector3d(ex, ey, hz);
  const auto a = vol.voxel_of(lo), b = vol.voxel_of(hi);
  for (int i = std::max(a[0], 0); i <= std::min(b[0], vol.dims[0] - 1); ++i) {
    for (int j = std::max(a[1], 0); j <= std::min(b[1], vol.dims[1] - 1); ++j) {
      const Eigen::Vector3d p = vol.centre(i, j, 0);
      const double dx = p.x() - part.centre.x(), dy = p.y() - part.centre.y();
      bool in = false;
      if (cyl) {
        in = dx * dx + dy * dy <= hx * hx;
      } else {
        const double lx = c * dx + s * dy, ly = -s * dx + c * dy;
        in = std::abs(lx) <= hx && std::abs(ly) <= hy;
      }
      if (!in) continue;
      for (int k = std::max(a[2], 0); k <= std::min(b[2], vol.dims[2] - 1); ++k) {
        const double z = (vol.base[2] + k + 0.5) * vol.voxel;
        if (std::abs(z - part.centre.z()) <= hz) vol.labels[vol.index(i, j, k)] = part.label;
      }
    }
  }
}

void rasterise_items(LabelVolume& vol, const std::vector<Item>& items) {
  for (const Item& it : items)
    for (const Part& p : it.parts) rasterise_part(vol, p);
}

}  // namespace occwm::synth
