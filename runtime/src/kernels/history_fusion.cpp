// The fused history (kernels/history_fusion.h): integration of a frame into the world-anchored
// code counts, and a forecast's vote sampled from them.
#include "kernels/history_fusion.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "kernels/geo_grid.h"
#include "kernels/parallel.h"

namespace occwm::kernels {
namespace {

using aligned_detail::kLanes;

constexpr double kFar = 1099511627776.0;  // 2^40 voxels

static_assert((kFusedX & (kFusedX - 1)) == 0 && (kFusedY & (kFusedY - 1)) == 0 &&
                  (kFusedZ & (kFusedZ - 1)) == 0,
              "the torus' sides are powers of two (indices by masking)");
static_assert(kFusedMaxHistory * kFusedWeight * 2 <= 65536, "counts fit a uint16");

// The entry of world voxel (x, y, z) on the torus (two's complement masks negative indices).
inline std::size_t entry(long x, long y, long z) noexcept {
  const std::size_t i = (static_cast<std::size_t>(x & (kFusedX - 1)) * kFusedY +
                         static_cast<std::size_t>(y & (kFusedY - 1))) *
                            kFusedZ +
                        static_cast<std::size_t>(z & (kFusedZ - 1));
  return i * kFusedCodes;
}

inline void bump(std::uint16_t* c, int code, int w, bool remove) noexcept {
  // Modular: removal is exact however the counts wrapped on the way.
  c[code] = static_cast<std::uint16_t>(remove ? c[code] - w : c[code] + w);
}

// One world voxel's contribution from a frame: q = its centre in the frame's voxel coordinates.
void integrate_voxel(std::uint16_t* cnt, const std::uint8_t* labels, const AlignedShape& s,
                     const double q[3], bool remove) noexcept {
  const int n[3] = {s.nx, s.ny, s.nz};
  long i0[3];
  int a[3];
  for (int ax = 0; ax < 3; ++ax) {
    // The box keeps q within a few voxels of the frame's grid (floor by truncation above -8;
    // further out the frame has nothing here either).
    const double u = q[ax] - 0.5;
    if (!(u > -8.0 && u < n[ax] + 8.0)) return;
    const long f = static_cast<long>(u + 8.0) - 8;
    i0[ax] = f;
    a[ax] = static_cast<int>((u - static_cast<double>(f)) * kFusedWeightSteps + 0.5);
    if (a[ax] == kFusedWeightSteps) {
      ++i0[ax];
      a[ax] = 0;
    }
    // No corner with weight inside the grid on this axis: the frame has nothing here.
    if (i0[ax] >= n[ax] || i0[ax] + (a[ax] > 0 ? 1 : 0) < 0) return;
  }
  const int k = kFusedWeightSteps;
  if (i0[0] >= 0 && i0[1] >= 0 && i0[2] >= 0 && i0[0] + 1 < s.nx && i0[1] + 1 < s.ny &&
      i0[2] + 1 < s.nz) {
    const long sy = s.nz, sx = static_cast<long>(s.ny) * s.nz;
    const std::uint8_t* b = labels + i0[0] * sx + i0[1] * sy + i0[2];
    const long off[8] = {0, 1, sy, sy + 1, sx, sx + 1, sx + sy, sx + sy + 1};
    int codes[8];
    bool uniform = true;
    for (int c = 0; c < 8; ++c) {
      const int v = b[off[c]];
      codes[c] = v == s.unknown ? s.classes : v;
      uniform = uniform && codes[c] == codes[0];
    }
    if (uniform) {
      bump(cnt, codes[0], kFusedWeight, remove);
      return;
    }
    int c = 0;
    for (int dx = 0; dx < 2; ++dx)
      for (int dy = 0; dy < 2; ++dy)
        for (int dz = 0; dz < 2; ++dz, ++c) {
          const int w = (dx ? a[0] : k - a[0]) * (dy ? a[1] : k - a[1]) * (dz ? a[2] : k - a[2]);
          if (w != 0) bump(cnt, codes[c], w, remove);
        }
    return;
  }
  for (int dx = 0; dx < 2; ++dx)
    for (int dy = 0; dy < 2; ++dy)
      for (int dz = 0; dz < 2; ++dz) {
        const int w = (dx ? a[0] : k - a[0]) * (dy ? a[1] : k - a[1]) * (dz ? a[2] : k - a[2]);
        if (w == 0) continue;
        const int code = aligned_detail::code_of(labels, s, i0[0] + dx, i0[1] + dy, i0[2] + dz);
        if (code <= s.classes) bump(cnt, code, w, remove);  // outside the frame: nothing
      }
}

}  // namespace

FusedBox fused_box(const GeoWarp& g, const AlignedShape& s) noexcept {
  FusedBox b;
  double lo[3] = {kFar, kFar, kFar}, hi[3] = {-kFar, -kFar, -kFar};
  for (int corner = 0; corner < 8; ++corner) {
    const double c[3] = {(corner & 4) ? s.nx : 0.0, (corner & 2) ? s.ny : 0.0,
                         (corner & 1) ? s.nz : 0.0};
    double q[3];
    aligned_detail::source_point(g, c[0], c[1], c[2], q);
    for (int a = 0; a < 3; ++a) {
      if (!(std::fabs(q[a]) < kFar)) return b;  // also NaN
      lo[a] = std::min(lo[a], q[a]);
      hi[a] = std::max(hi[a], q[a]);
    }
  }
  // A world voxel g takes part when its centre lies within one voxel of the grid's extent (its
  // trilinear neighbourhood then reaches a grid voxel): one voxel of margin more each side.
  for (int a = 0; a < 3; ++a) {
    b.lo[a] = static_cast<long>(std::floor(lo[a])) - 2;
    b.hi[a] = static_cast<long>(std::floor(hi[a])) + 2;
  }
  b.ok = true;
  return b;
}

bool fused_fits(const FusedBox* boxes, int n) noexcept {
  if (n < 1) return true;
  long lo[3], hi[3];
  for (int a = 0; a < 3; ++a) {
    lo[a] = boxes[0].lo[a];
    hi[a] = boxes[0].hi[a];
  }
  for (int i = 0; i < n; ++i) {
    if (!boxes[i].ok) return false;
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], boxes[i].lo[a]);
      hi[a] = std::max(hi[a], boxes[i].hi[a]);
    }
  }
  return hi[0] - lo[0] <= kFusedX && hi[1] - lo[1] <= kFusedY && hi[2] - lo[2] <= kFusedZ;
}

void fused_integrate(std::uint16_t* counts, const std::uint8_t* labels, const AlignedShape& s,
                     const GeoWarp& w, const FusedBox& box, bool remove,
                     const Exec& exec) noexcept {
  if (!box.ok || s.classes + 1 > kFusedCodes) return;
  const long nx = box.hi[0] - box.lo[0];
  if (nx <= 0 || box.hi[1] <= box.lo[1] || box.hi[2] <= box.lo[2]) return;
  // x rows of the box land on distinct torus rows unless the box is wider than the torus: then
  // one thread, so that no two threads add to one entry.
  const int threads = nx <= kFusedX ? exec.threads : 1;
  parallel_ranges(
      static_cast<int>(std::min(nx, 1L << 30)), threads,
      [&](int x0, int x1) {
        for (long gx = box.lo[0] + x0; gx < box.lo[0] + x1; ++gx)
          for (long gy = box.lo[1]; gy < box.hi[1]; ++gy)
            for (long gz = box.lo[2]; gz < box.hi[2]; ++gz) {
              double q[3];
              aligned_detail::source_point(w, static_cast<double>(gx) + 0.5,
                                           static_cast<double>(gy) + 0.5,
                                           static_cast<double>(gz) + 0.5, q);
              integrate_voxel(counts + entry(gx, gy, gz), labels, s, q, remove);
            }
      },
      nx * (box.hi[1] - box.lo[1]) * (box.hi[2] - box.lo[2]) * 16);
}

void fused_votes(const FusedVotes& f, const AlignedShape& s, int x, int y, int z0, int lanes,
                 double (*acc)[kLanes]) noexcept {
  const int known = s.classes + 1;  // codes 0..K
  const double inv = 1.0 / kFusedWeight;
  for (int l = 0; l < lanes; ++l) {
    double q[3];
    aligned_detail::source_point(f.grid_to_world, x + 0.5, y + 0.5, z0 + l + 0.5, q);
    long g0[3];
    float w1[3];
    for (int a = 0; a < 3; ++a) {
      // fused_fits keeps the forecast's grid within 2^40 voxels: floor by truncation.
      const double u = std::clamp(q[a] - 0.5, -kFar, kFar);
      long fl = static_cast<long>(u);
      if (u < static_cast<double>(fl)) --fl;
      g0[a] = fl;
      w1[a] = static_cast<float>(u - static_cast<double>(fl));
    }
    const std::uint16_t* corner[8];
    bool uniform = true;
    int c = 0;
    for (int dx = 0; dx < 2; ++dx)
      for (int dy = 0; dy < 2; ++dy)
        for (int dz = 0; dz < 2; ++dz, ++c) {
          corner[c] = f.counts + entry(g0[0] + dx, g0[1] + dy, g0[2] + dz);
          uniform = uniform && (c == 0 || std::memcmp(corner[c], corner[0], kFusedCodes * 2) == 0);
        }
    float sum[kFusedCodes];
    if (uniform) {
      for (int k = 0; k < kFusedCodes; ++k) sum[k] = static_cast<float>(corner[0][k]);
    } else {
      // Corners in (dx, dy, dz) order, each weight the product of the axes' in float.
      for (int k = 0; k < kFusedCodes; ++k) sum[k] = 0.0f;
      c = 0;
      for (int dx = 0; dx < 2; ++dx)
        for (int dy = 0; dy < 2; ++dy)
          for (int dz = 0; dz < 2; ++dz, ++c) {
            const float wt = ((dx ? w1[0] : 1.0f - w1[0]) * (dy ? w1[1] : 1.0f - w1[1])) *
                             (dz ? w1[2] : 1.0f - w1[2]);
            const std::uint16_t* p = corner[c];
            for (int k = 0; k < kFusedCodes; ++k) sum[k] += wt * static_cast<float>(p[k]);
          }
    }
    double seen = 0.0;
    for (int k = 0; k < known; ++k) {
      if (sum[k] == 0.0f) continue;
      const double v = static_cast<double>(sum[k]) * inv;
      acc[k][l] += v;
      seen += v;
    }
    // Outside every frame: the frames' mass the sample does not hold (rounding below 1e-6 of a
    // frame is none).
    const double out = static_cast<double>(f.frames) - seen;
    if (out > 1e-6) acc[s.classes + 1][l] += out;
  }
}

}  // namespace occwm::kernels
