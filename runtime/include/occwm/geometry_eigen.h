#pragma once
// Eigen views of the runtime's 4x4 transforms, for code that does pose arithmetic (the tools,
// the tests, an embedder that already uses Eigen). Header-only and optional: occwm's other
// headers never include it, so an embedder that does not include it needs no Eigen. Including it
// needs Eigen 3.4 on the include path (the installed occwm::runtime target does not add it).
#include <cstddef>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "occwm/geometry.h"

namespace occwm {

inline Eigen::Matrix4d to_eigen(const Mat4& m) {
  Eigen::Matrix4d e;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c)
      e(r, c) = static_cast<double>(m[static_cast<std::size_t>(r * 4 + c)]);
  return e;
}

inline Mat4 from_eigen(const Eigen::Matrix4d& e) {
  Mat4 m{};
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c)
      m[static_cast<std::size_t>(r * 4 + c)] = static_cast<float>(e(r, c));
  return m;
}

// Inverse of a rigid transform (R^T, -R^T t).
inline Eigen::Matrix4d rigid_inverse(const Eigen::Matrix4d& m) {
  Eigen::Matrix4d inv = Eigen::Matrix4d::Identity();
  const Eigen::Matrix3d rt = m.topLeftCorner<3, 3>().transpose();
  inv.topLeftCorner<3, 3>() = rt;
  inv.topRightCorner<3, 1>() = -rt * m.topRightCorner<3, 1>();
  return inv;
}

}  // namespace occwm
