#include "occwm/geometry.h"

#include <cmath>
#include <sstream>

#include "occwm/geometry_eigen.h"

namespace occwm {

Mat4 identity4() { return {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}; }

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

}  // namespace occwm
