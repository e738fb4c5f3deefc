#pragma once
// Cutting each frame's 60 x 60 x 36 local grid out of the scene's observed volume.
//
// Placement (world mode, the default, like Occ-ScanNet): the box is axis-aligned with the world;
// its horizontal centre is `ahead` metres in front of the camera along the horizontal viewing
// direction, its bottom `below_floor` voxels below the floor surface (so with the default 1 the
// floor's top voxel layer is k = 0), and its minimum corner is rounded to the world voxel
// lattice, so the labels are an exact crop of the observed volume. Yaw mode: the box turns with
// the camera yaw (grid x = horizontal viewing direction, y = left, z = up), centred on the camera
// across, spanning -(2.4 - ahead) .. ahead + 2.4 along; labels are sampled nearest-neighbour.
#include <vector>

#include <Eigen/Core>

#include "occwm/grid.h"
#include "occwm/sequence.h"
#include "occwm/synth/trajectory.h"
#include "occwm/synth/volume.h"

namespace occwm::synth {

struct GridPlacement {
  double ahead = 2.0;   // metres from the camera to the box centre, horizontally
  int below_floor = 1;  // voxels of box below the floor surface
  bool yaw_aligned = false;
  double view_min_depth = 0.1;  // in-view depth range along the optical axis (metres)
  double view_max_depth = 4.0;
};

struct LocalGrid {
  std::vector<std::uint8_t> labels;   // GridSpec layout, (i * 60 + j) * 36 + k
  std::vector<std::uint8_t> in_view;  // 1 where the voxel centre projects into the image
  Eigen::Matrix4d grid_to_world = Eigen::Matrix4d::Identity();
};

// The grid-frame origin (minimum corner) and axes for a pose.
Eigen::Matrix4d grid_pose(const CameraPose& pose, const GridPlacement& gp, double voxel);

// In-view is a frustum test without occlusion: the voxel centre lies at a depth between
// view_min_depth and view_max_depth and projects inside the image.
LocalGrid cut_local_grid(const LabelVolume& observed, const CameraPose& pose, const Intrinsics& k,
                         const GridPlacement& gp, const GridSpec& spec = {});

}  // namespace occwm::synth
