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

}  // namespace occwm::synth
