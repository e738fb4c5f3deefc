#pragma once
// Procedural indoor scenes and exploration trajectories: the synthetic occupancy benchmark.
#include <cstdint>
#include <string>

#include "occwm/sequence.h"

namespace occwm::synth {

struct SynthOptions {
  int frames = 100;               // frames per scene
  bool yaw_aligned_grid = false;  // default: local grid axis-aligned with the world (as real data)
};

// Generates one scene's sequence, deterministically from scene_seed.
Sequence generate_scene(std::uint64_t scene_seed, const std::string& scene_id,
                        const std::string& split, const SynthOptions& opts = {});

}  // namespace occwm::synth
