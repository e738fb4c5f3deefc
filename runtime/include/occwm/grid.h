#pragma once
// The local voxel grid: dimensions, voxel size and index arithmetic.
#include <array>
#include <cstddef>
#include <cstdint>

namespace occwm {

inline constexpr int kGridX = 60;
inline constexpr int kGridY = 60;
inline constexpr int kGridZ = 36;  // height
inline constexpr float kVoxelSize = 0.08f;

struct GridSpec {
  std::array<int, 3> dims{kGridX, kGridY, kGridZ};
  float voxel_size = kVoxelSize;

  [[nodiscard]] std::size_t voxel_count() const {
    return static_cast<std::size_t>(dims[0]) * static_cast<std::size_t>(dims[1]) *
           static_cast<std::size_t>(dims[2]);
  }
  // Height (k) fastest, then j, then i: the layout of Occ-ScanNet's target_1_4 [x][y][z].
  [[nodiscard]] std::size_t index(int i, int j, int k) const {
    return (static_cast<std::size_t>(i) * static_cast<std::size_t>(dims[1]) +
            static_cast<std::size_t>(j)) *
               static_cast<std::size_t>(dims[2]) +
           static_cast<std::size_t>(k);
  }
  bool operator==(const GridSpec&) const = default;
};

}  // namespace occwm
