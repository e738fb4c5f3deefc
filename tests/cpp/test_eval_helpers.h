#pragma once
// Hand-made test sequences for the render / stats / baseline / eval tests: a small furnished room
// sampled through a moving, axis-aligned grid, so consecutive frames are consistent views of one
// static scene (what pose-warp is meant to exploit).
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>

#include <Eigen/Core>

#include "occwm/classes.h"
#include "occwm/geometry.h"
#include "occwm/geometry_eigen.h"
#include "occwm/sequence.h"

namespace occwm::testing {

// Quick compression for test files (the default level 19 is slow).
inline const WriteOptions kFast{3};

struct Box {
  double x0, y0, z0, x1, y1, z1;
  std::uint8_t label;
  [[nodiscard]] bool contains(double x, double y, double z) const {
    return x >= x0 && x < x1 && y >= y0 && y < y1 && z >= z0 && z < z1;
  }
};

// Room of 6 x 5 m, 2.6 m high, walls 0.2 m thick; outside the walls is unknown.
inline std::uint8_t room_label(double x, double y, double z) {
  if (x < -0.2 || y < -0.2 || x > 6.2 || y > 5.2 || z < -0.08 || z > 2.68) return kUnknown;
  if (z < 0.0) return to_u8(Label::Floor);
  if (z >= 2.6) return to_u8(Label::Ceiling);
  const bool in_wall = x < 0.0 || y < 0.0 || x >= 6.0 || y >= 5.0;
  if (in_wall) {
    if (x >= 6.0 && y > 1.5 && y < 2.7 && z > 0.9 && z < 2.1) return to_u8(Label::Window);
    return to_u8(Label::Wall);
  }
  static const Box boxes[] = {
      {2.0, 2.0, 0.0, 3.0, 3.1, 0.72, to_u8(Label::Table)},
      {2.2, 2.3, 0.72, 2.5, 2.6, 0.9, to_u8(Label::Objects)},
      {1.3, 2.2, 0.0, 1.8, 2.7, 0.9, to_u8(Label::Chair)},
      {4.0, 0.0, 0.0, 5.9, 2.0, 0.6, to_u8(Label::Bed)},
      {0.0, 3.6, 0.0, 0.9, 5.0, 0.85, to_u8(Label::Sofa)},
      {5.6, 3.2, 0.0, 6.0, 4.4, 0.7, to_u8(Label::Furniture)},
      {5.8, 3.4, 0.7, 5.95, 4.2, 1.3, to_u8(Label::Tvs)},
  };
  for (const auto& b : boxes) {
    if (b.contains(x, y, z)) return b.label;
  }
  return kEmpty;
}

// A camera at (cx, cy, 1.4) looking horizontally along yaw, tilted down by 20 degrees (OpenCV
// axes: x right, y down, z forward). The grid is axis-aligned with the world, its centre 2.2 m
// ahead of the camera, its floor at z = -0.08 (so layer k = 0 is the floor).
inline Frame room_frame(const GridSpec& grid, std::uint32_t index, double cx, double cy, double yaw,
                        bool masks) {
  Frame f;
  f.index = index;
  const double pitch = -20.0 * 3.14159265358979 / 180.0;
  const Eigen::Vector3d fwd(std::cos(yaw) * std::cos(pitch), std::sin(yaw) * std::cos(pitch),
                            std::sin(pitch));
  const Eigen::Vector3d right = fwd.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d down = fwd.cross(right);
  Eigen::Matrix4d c2w = Eigen::Matrix4d::Identity();
  c2w.block<3, 1>(0, 0) = right;
  c2w.block<3, 1>(0, 1) = down;
  c2w.block<3, 1>(0, 2) = fwd;
  c2w.block<3, 1>(0, 3) = Eigen::Vector3d(cx, cy, 1.4);
  f.cam_to_world = from_eigen(c2w);
  const double s = static_cast<double>(grid.voxel_size);
  const double ex = grid.dims[0] * s, ey = grid.dims[1] * s;
  Eigen::Matrix4d g2w = Eigen::Matrix4d::Identity();
  g2w(0, 3) = cx + 2.2 * std::cos(yaw) - ex / 2;
  g2w(1, 3) = cy + 2.2 * std::sin(yaw) - ey / 2;
  g2w(2, 3) = -0.08;
  f.grid_to_world = from_eigen(g2w);
  const Eigen::Matrix4d w2c = rigid_inverse(to_eigen(f.cam_to_world));
  const Eigen::Matrix4d g2w_f = to_eigen(f.grid_to_world);
  f.labels.resize(grid.voxel_count());
  if (masks) f.in_view.resize(grid.voxel_count());
  for (int i = 0; i < grid.dims[0]; ++i) {
    for (int j = 0; j < grid.dims[1]; ++j) {
      for (int k = 0; k < grid.dims[2]; ++k) {
        const Eigen::Vector4d p =
            g2w_f * Eigen::Vector4d((i + 0.5) * s, (j + 0.5) * s, (k + 0.5) * s, 1.0);
        const std::size_t idx = grid.index(i, j, k);
        f.labels[idx] = room_label(p.x(), p.y(), p.z());
        if (masks) {
          const Eigen::Vector4d q = w2c * p;
          const double u = 577.0 * q.x() / q.z() + 319.5, v = 577.0 * q.y() / q.z() + 239.5;
          f.in_view[idx] = q.z() > 0.1 && q.z() < 4.0 && u >= 0 && u < 640 && v >= 0 && v < 480;
        }
      }
    }
  }
  return f;
}

// A walk through the room: the camera moves ~6 cm and turns ~3 degrees per frame.
inline Sequence make_room_sequence(int frames, const std::string& scene_id = "room_test",
                                   bool masks = true, GridSpec grid = {}) {
  Sequence s;
  s.scene_id = scene_id;
  s.split = "val";
  s.source = "occwm unit test room";
  s.grid = grid;
  s.classes = default_classes();
  for (int t = 0; t < frames; ++t) {
    const double cx = 1.0 + 0.06 * t, cy = 1.0 + 0.02 * t, yaw = 0.5 + 0.05 * t;
    s.frames.push_back(room_frame(grid, static_cast<std::uint32_t>(t), cx, cy, yaw, masks));
  }
  return s;
}

inline std::filesystem::path temp_dir(const std::string& name) {
  const auto p = std::filesystem::temp_directory_path() /
                 ("occwm_evaltest_" + std::to_string(::getpid()) + "_" + name);
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p;
}

}  // namespace occwm::testing
