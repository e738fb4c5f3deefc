#pragma once
// What the whole scan observed: rays from every frame's camera cast through the world volume.
#include <vector>

#include "occwm/sequence.h"
#include "occwm/synth/trajectory.h"
#include "occwm/synth/volume.h"

namespace occwm::synth {

struct VisibilityOptions {
  int rays_x = 160;        // rays across the image (pixel grid subsampled evenly)
  int rays_y = 120;        // rays down the image
  double max_range = 4.0;  // metres along the ray, like a depth sensor's useful range
  // Depth sensors return nothing at grazing incidence: a hit whose angle between the ray and
  // the surface normal exceeds this leaves the surface unobserved.
  double max_incidence_deg = 90.0;
  bool grazing_keeps_free = true;  // free space in front of a grazing hit still counts as seen
};

// Casts rays_x * rays_y rays per pose (3D DDA, Amanatides-Woo). Voxels a ray passes through
// (empty) and the first occupied voxel it hits are observed; the union over all poses is
// returned as a volume holding the world label where observed and 255 elsewhere.
LabelVolume observe(const LabelVolume& world, const std::vector<CameraPose>& poses,
                    const Intrinsics& k, const VisibilityOptions& opts = {});

// One ray's first occupied voxel (within max_range metres): its distance along the ray (metres,
// where the ray enters it) and label; hit == false when the ray leaves the volume or its range.
struct RayHit {
  bool hit = false;
  double t = 0.0;
  std::uint8_t label = 0;
};
RayHit first_hit(const LabelVolume& world, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                 double max_range);

// Marks every voxel of `out` (a volume on world's lattice) that the ray passes through before
// t_stop metres as empty where it is still 255: the free space a depth reading of t_stop implies.
void mark_free(LabelVolume& out, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_stop);

// The unit ray directions of the rays_x * rays_y sample pixels of a camera (world axes), row by
// row, and their pixel coordinates.
void ray_directions(const CameraPose& pose, const Intrinsics& k, int rays_x, int rays_y,
                    std::vector<Eigen::Vector3d>& dirs);

}  // namespace occwm::synth
