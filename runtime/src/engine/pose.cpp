#include "engine/pose.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace occwm::engine {
namespace {

constexpr double kTol = 1e-3;
// Poses further out than this are refused: beyond it the pose features and the geometry head's
// voxel coordinates leave the range where float arithmetic and int conversion are defined
// (1,000 km: any indoor robot's world frame is far inside it).
constexpr double kMaxTranslation = 1e6;

}  // namespace

void relative_transform(const std::array<double, 16>& a, const std::array<double, 16>& b,
                        double out[16]) noexcept {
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

namespace {

void to_9d(const double m[16], float* out) {
  const int src[9] = {3, 7, 11, 0, 4, 8, 1, 5, 9};  // t, then columns 0 and 1 of R
  for (int i = 0; i < 9; ++i) out[i] = static_cast<float>(m[src[i]]);
}

}  // namespace

Status check_rigid(const std::array<double, 16>& m, const char* what) noexcept {
  for (int i = 0; i < 16; ++i) {
    if (!std::isfinite(m[i]))
      return Status::error(StatusCode::kInvalidArgument, "%s: element %d is not finite", what, i);
  }
  for (int i : {3, 7, 11}) {
    if (std::abs(m[i]) > kMaxTranslation) {
      return Status::error(StatusCode::kInvalidArgument,
                           "%s: translation %.3g m is beyond +-%.0f m (element %d)", what, m[i],
                           kMaxTranslation, i);
    }
  }
  if (std::abs(m[12]) > 1e-6 || std::abs(m[13]) > 1e-6 || std::abs(m[14]) > 1e-6 ||
      std::abs(m[15] - 1.0) > 1e-6) {
    return Status::error(StatusCode::kInvalidArgument, "%s: last row is not 0 0 0 1", what);
  }
  double worst = 0.0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double d = 0.0;  // column i . column j
      for (int k = 0; k < 3; ++k) d += m[k * 4 + i] * m[k * 4 + j];
      worst = std::max(worst, std::abs(d - (i == j ? 1.0 : 0.0)));
    }
  if (worst > kTol) {
    return Status::error(StatusCode::kInvalidArgument,
                         "%s: rotation is not orthonormal (|R^T R - I| = %.3g)", what, worst);
  }
  const double det = m[0] * (m[5] * m[10] - m[6] * m[9]) - m[1] * (m[4] * m[10] - m[6] * m[8]) +
                     m[2] * (m[4] * m[9] - m[5] * m[8]);
  if (std::abs(det - 1.0) > kTol) {
    return Status::error(StatusCode::kInvalidArgument,
                         "%s: rotation has determinant %.3g (a reflection?)", what, det);
  }
  return Status::ok();
}

Status check_pose(const FramePose& p, const char* what) noexcept {
  char buf[96];
  std::snprintf(buf, sizeof buf, "%s cam_to_world", what);
  if (Status s = check_rigid(p.cam_to_world, buf); !s) return s;
  std::snprintf(buf, sizeof buf, "%s grid_to_world", what);
  return check_rigid(p.grid_to_world, buf);
}

void encode_pose(const FramePose& cur, const FramePose& next, float out[kPoseDim]) noexcept {
  double rel[16];
  relative_transform(cur.cam_to_world, next.cam_to_world, rel);
  to_9d(rel, out);
  relative_transform(cur.grid_to_world, next.grid_to_world, rel);
  to_9d(rel, out + 9);
}

}  // namespace occwm::engine
