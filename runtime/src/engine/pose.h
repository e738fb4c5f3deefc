// Frame poses: validation and the world model's pose condition (rel_cam_grid_9d_x2).
#pragma once

#include <array>

#include "occwm/session_params.h"
#include "occwm/status.h"

namespace occwm::engine {

inline constexpr int kPoseDim = 18;

// Ok when m is finite, its last row is 0 0 0 1 and its rotation is orthonormal with det +1
// (within 1e-3, enough for float32-stored poses); else kInvalidArgument naming `what`.
Status check_rigid(const std::array<double, 16>& m, const char* what) noexcept;
Status check_pose(const FramePose& p, const char* what) noexcept;

// inv(a) b for rigid a (R^T, -R^T t), row-major 4x4, in double.
void relative_transform(const std::array<double, 16>& a, const std::array<double, 16>& b,
                        double out[16]) noexcept;

// The condition of a frame at `cur` whose next frame is at `next`: inv(C_t) C_t+1 and
// inv(G_t) G_t+1, each as t_x t_y t_z R00 R10 R20 R01 R11 R21, camera first; in double, then
// rounded to float.
void encode_pose(const FramePose& cur, const FramePose& next, float out[kPoseDim]) noexcept;

}  // namespace occwm::engine
