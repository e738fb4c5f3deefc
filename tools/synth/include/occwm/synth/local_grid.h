#pragma once
// Each frame's 60 x 60 x 36 local grid, voxelised on its own from the scene's observed volume.
//
// The scene volumes are finer than the local grid (SynthOptions::scene_voxel, 0.04 m = half an
// output voxel), so the output voxel is never a copy of one scene voxel.
//
// Placement (world mode, the default, like Occ-ScanNet): the box is axis-aligned with the world;
// its horizontal centre is `ahead` metres in front of the camera along the horizontal viewing
// direction. Frame lattice (default): the minimum corner is used as it falls (not rounded to any
// lattice) in x and y, and in z the box's lattice is anchored on the camera height (the camera
// centre lies on a voxel face plane) with its bottom the first such plane at least `below_floor`
// voxels below the floor surface, so the bottom is 1-2 voxels below the floor. Two frames'
// lattices therefore differ by arbitrary sub-voxel offsets, as in the real data, where every
// frame is voxelised at its own camera-derived voxel_origin. Shared lattice (option): the
// corner is rounded to the world's 0.08 m lattice and the bottom is exactly `below_floor`
// voxels below the floor, so every frame is an exact crop of one scene-wide 0.08 m volume.
// Yaw mode: the box turns with the camera yaw (grid x = horizontal viewing direction, y = left,
// z = up), centred on the camera across, spanning -(2.4 - ahead) .. ahead + 2.4 along; z as in
// world mode.
//
// Labels (containment): per axis, the half-open interval of an output voxel (0.08 m) holds
// exactly n = 0.08 / scene_voxel fine voxel centres, so every output voxel owns exactly n^3 fine
// voxels and every fine voxel belongs to exactly one output voxel. The output label is
// vote_label() of those n^3 labels. Yaw mode samples the fine volume nearest-neighbour at the
// n^3 sub-voxel centres of each output voxel (which is the containment rule again when the grid
// is axis-aligned) and applies the same vote.
//
// In-view is a frustum test on output voxel centres, without occlusion.
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "occwm/grid.h"
#include "occwm/sequence.h"
#include "occwm/synth/trajectory.h"
#include "occwm/synth/volume.h"

namespace occwm::synth {

// The order in which equally frequent occupied classes win a vote: small and thin things before
// large and structural ones (so a chair leg or a screen beside a wall survives): tvs, objects,
// window, chair, table, sofa, bed, furniture, ceiling, wall, floor; person (the people track's
// class) before all of them.
inline constexpr std::array<std::uint8_t, 12> kVoteOrder = {12, 9, 11, 4, 5, 8, 7, 6, 10, 1, 3, 2};

// Output label of one voxel from the fine labels it owns: the most frequent occupied class
// (1..12, person included) when any is occupied (ties by kVoteOrder); otherwise 0 (empty) when
// any is observed empty; otherwise 255 (unknown). Labels outside 0..12 and 255 count as unknown.
std::uint8_t vote_label(std::span<const std::uint8_t> fine);

struct GridPlacement {
  double ahead = 2.0;   // metres from the camera to the box centre, horizontally
  int below_floor = 1;  // voxels of box below the floor surface (at least)
  bool yaw_aligned = false;
  bool shared_lattice = false;  // round the origin to the world's 0.08 m lattice
  double view_min_depth = 0.1;  // in-view depth range along the optical axis (metres)
  double view_max_depth = 4.0;
};

struct LocalGrid {
  std::vector<std::uint8_t> labels;   // GridSpec layout, (i * 60 + j) * 36 + k
  std::vector<std::uint8_t> in_view;  // 1 where the voxel centre projects into the image
  Eigen::Matrix4d grid_to_world = Eigen::Matrix4d::Identity();
};

// The grid-frame origin (minimum corner) and axes for a pose. The result is rounded to float
// precision, so the transform stored in a file is exactly the one the labels were cut with.
Eigen::Matrix4d grid_pose(const CameraPose& pose, const GridPlacement& gp, double voxel);

// Containment voxelisation of `fine` into an axis-aligned grid with minimum corner `origin`
// (world metres). spec.voxel_size must be a whole multiple of fine.voxel. Voxels of the grid
// that own no fine voxel of the volume are 255.
void voxelise_aligned(const LabelVolume& fine, const Eigen::Vector3d& origin, const GridSpec& spec,
                      std::span<std::uint8_t> out);

// The same vote for a rotated grid, from nearest-neighbour samples at the sub-voxel centres.
void voxelise_sampled(const LabelVolume& fine, const Eigen::Matrix4d& grid_to_world,
                      const GridSpec& spec, std::span<std::uint8_t> out);

LocalGrid cut_local_grid(const LabelVolume& observed, const CameraPose& pose, const Intrinsics& k,
                         const GridPlacement& gp, const GridSpec& spec = {});

}  // namespace occwm::synth
