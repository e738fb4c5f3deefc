#pragma once
// Rasterising furniture primitives into the world label volume.
#include <vector>

#include "occwm/synth/scene.h"
#include "occwm/synth/volume.h"

namespace occwm::synth {

// Writes every part of every item into vol, in order (later items overwrite earlier ones; small
// objects come after their hosts). A voxel takes a part's label when its centre lies inside the
// part; parts thinner than one voxel are widened to one voxel so legs and panels never vanish.
void rasterise_items(LabelVolume& vol, const std::vector<Item>& items);
void rasterise_part(LabelVolume& vol, const Part& part);

}  // namespace occwm::synth
