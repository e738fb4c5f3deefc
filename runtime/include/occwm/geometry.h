#pragma once
// Small fixed-size geometry: 4x4 row-major float transforms and the checks the file formats
// apply to them. Eigen is used for the arithmetic; the storage type stays a plain array so it
// maps one-to-one onto the file format.
#include <array>
#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace occwm {

using Mat4 = std::array<float, 16>;  // row-major

Mat4 identity4();
Eigen::Matrix4d to_eigen(const Mat4& m);
Mat4 from_eigen(const Eigen::Matrix4d& m);

// Empty string when m is a finite rigid transform (orthonormal rotation with det +1 within
// tol, last row 0 0 0 1); otherwise a description of the first problem found.
std::string rigid_transform_problem(const Mat4& m, double tol = 1e-3);

// Inverse of a rigid transform (R^T, -R^T t).
Eigen::Matrix4d rigid_inverse(const Eigen::Matrix4d& m);

}  // namespace occwm
