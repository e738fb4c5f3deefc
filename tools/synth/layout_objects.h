#pragma once
// Small objects of the layout (private to tools/synth): Poisson-like counts per surface by the
// host's kind (books fill shelves, desks get keyboards and laptops, counters bottles and bowls),
// plus floor clutter near the walls.
#include "layout_planner.h"

namespace occwm::synth::layout {

// Small objects on every surface placed so far and on the floor.
void scatter_objects(Planner& P);

}  // namespace occwm::synth::layout
