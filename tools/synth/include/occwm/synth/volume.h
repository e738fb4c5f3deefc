#pragma once
// A dense label volume on a world voxel lattice (z up). Voxel (i, j, k) spans
// [(base + idx) * voxel, (base + idx + 1) * voxel) per axis, so volumes of the same voxel size
// line up exactly. The scene volumes (world, observed) use a finer voxel than the local grids
// (SynthOptions::scene_voxel, 0.04 m by default); local_grid.h voxelises them per frame.
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "occwm/classes.h"
#include "occwm/grid.h"

namespace occwm::synth {

struct LabelVolume {
  std::array<int, 3> dims{0, 0, 0};
  std::array<int, 3> base{0, 0, 0};  // lattice index of voxel (0, 0, 0)
  double voxel = static_cast<double>(kVoxelSize);
  std::vector<std::uint8_t> labels;

  LabelVolume() = default;
  LabelVolume(std::array<int, 3> d, std::array<int, 3> b, std::uint8_t fill,
              double voxel_size = static_cast<double>(kVoxelSize))
      : dims(d), base(b), voxel(voxel_size), labels(count(), fill) {}

  [[nodiscard]] std::size_t count() const {
    return static_cast<std::size_t>(dims[0]) * static_cast<std::size_t>(dims[1]) *
           static_cast<std::size_t>(dims[2]);
  }
  [[nodiscard]] std::size_t index(int i, int j, int k) const {
    return (static_cast<std::size_t>(i) * static_cast<std::size_t>(dims[1]) +
            static_cast<std::size_t>(j)) *
               static_cast<std::size_t>(dims[2]) +
           static_cast<std::size_t>(k);
  }
  [[nodiscard]] bool contains(int i, int j, int k) const {
    return i >= 0 && j >= 0 && k >= 0 && i < dims[0] && j < dims[1] && k < dims[2];
  }
  [[nodiscard]] std::uint8_t get(int i, int j, int k, std::uint8_t outside = kUnknown) const {
    return contains(i, j, k) ? labels[index(i, j, k)] : outside;
  }
  void set(int i, int j, int k, std::uint8_t v) {
    if (contains(i, j, k)) labels[index(i, j, k)] = v;
  }
  // World coordinate of the minimum corner of voxel (0, 0, 0).
  [[nodiscard]] Eigen::Vector3d origin() const {
    return {base[0] * voxel, base[1] * voxel, base[2] * voxel};
  }
  [[nodiscard]] Eigen::Vector3d centre(int i, int j, int k) const {
    return {(base[0] + i + 0.5) * voxel, (base[1] + j + 0.5) * voxel, (base[2] + k + 0.5) * voxel};
  }
  // Index (possibly outside the volume) of the voxel containing world point p.
  [[nodiscard]] std::array<int, 3> voxel_of(const Eigen::Vector3d& p) const {
    return {static_cast<int>(std::floor(p.x() / voxel)) - base[0],
            static_cast<int>(std::floor(p.y() / voxel)) - base[1],
            static_cast<int>(std::floor(p.z() / voxel)) - base[2]};
  }
};

}  // namespace occwm::synth
