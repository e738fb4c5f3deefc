#pragma once
// The `mono` observer (observer.h): a monocular semantic scene completion network's output for
// one frame, every voxel of the frame's grid labelled 0..11.
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "occwm/grid.h"
#include "occwm/sequence.h"
#include "occwm/synth/generator.h"
#include "occwm/synth/observer.h"
#include "occwm/synth/visibility.h"

namespace occwm::synth {

// The observation of frame `frame` (its pose and grid placement) of the room `world` as it is at
// that frame: deterministic in (scene_seed, frame, the options).
std::vector<std::uint8_t> mono_observation(std::uint64_t scene_seed, const LabelVolume& world,
                                           const CameraPose& pose, const Intrinsics& k,
                                           const Eigen::Matrix4d& grid_to_world,
                                           const GridSpec& spec, const VisibilityOptions& vo,
                                           const MonoOptions& m, std::uint64_t frame);

// SynthOptions' ray settings as VisibilityOptions.
VisibilityOptions visibility_options(const SynthOptions& opts);

// Applies opts.observer to a sequence made from w (make_sequence calls it): fills each frame's
// observation channel. Nothing for the ground-truth observer without drift.
void apply_observer(const SceneWorld& w, const SynthOptions& opts, Sequence& seq);

}  // namespace occwm::synth
