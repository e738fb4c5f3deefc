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
};

// Casts rays_x * rays_y rays per pose (3D DDA, Amanatides-Woo). Voxels a ray passes through
// (empty) and the first occupied voxel it hits are observed; the union over all poses is
// returned as a volume holding the world label where observed and 255 elsewhere.
LabelVolume observe(const LabelVolume& world, const std::vector<CameraPose>& poses,
                    const Intrinsics& k, const VisibilityOptions& opts = {});

}  // namespace occwm::synth
