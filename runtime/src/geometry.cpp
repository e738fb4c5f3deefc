#include "occwm/geometry.h"

#include <cmath>
#include <sstream>

namespace occwm {

Mat4 identity4() { return {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}; }

Eigen::Matrix4d to_eigen(const Mat4& m) {
  Eigen::Matrix4d e;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c)
      e(r, c) = static_cast<double>(m[static_cast<std::size_t>(r * 4 + c)]);
  return e;
}

Mat4 from_eigen(const Eigen::Matrix4d& e) {
  Mat4 m{};
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c)
      m[static_cast<std::size_t>(r * 4 + c)] = static_cast<float>(e(r, c));
  return m;
}

std::string rigid_transform_problem(const Mat4& m, double tol) {
  for (std::size_t i = 0; i < 16; ++i) {
    if (!std::isfinite(m[i])) {
      std::ostringstream s;
      s << "element " << i << " is not finite";
      return s.str();
    }
  }
  if (m[12] != 0.0f || m[13] != 0.0f || m[14] != 0.0f || m[15] != 1.0f) {
    return "last row is not 0 0 0 1";
  }
  const Eigen::Matrix4d e = to_eigen(m);
  const Eigen::Matrix3d r = e.topLeftCorner<3, 3>();
  const double ortho = (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (ortho > tol) {
    std::ostringstream s;
    s << "rotation is not orthonormal (max |R^T R - I| = " << ortho << ")";
    return s.str();
  }
  const double det = r.determinant();
  if (std::abs(det - 1.0) > tol) {
    std::ostringstream s;
    s << "rotation determinant is " << det << ", not +1";
    return s.str();
  }
  return {};
}

Eigen::Matrix4d rigid_inverse(const Eigen::Matrix4d& m) {
  Eigen::Matrix4d inv = Eigen::Matrix4d::Identity();
  const Eigen::Matrix3d rt = m.topLeftCorner<3, 3>().transpose();
  inv.topLeftCorner<3, 3>() = rt;
  inv.topRightCorner<3, 1>() = -rt * m.topRightCorner<3, 1>();
  return inv;
}

}  // namespace occwm
