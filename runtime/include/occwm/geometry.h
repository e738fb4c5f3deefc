#pragma once
// Small fixed-size geometry: 4x4 row-major float transforms and the checks the file formats
// apply to them. The storage type is a plain array so it maps one-to-one onto the file format;
// occwm/geometry_eigen.h (optional, needs Eigen) converts to and from Eigen matrices.
#include <array>
#include <string>

namespace occwm {

using Mat4 = std::array<float, 16>;  // row-major

Mat4 identity4();

// Empty string when m is a finite rigid transform (orthonormal rotation with det +1 within
// tol, last row 0 0 0 1); otherwise a description of the first problem found.
std::string rigid_transform_problem(const Mat4& m, double tol = 1e-3);

}  // namespace occwm
