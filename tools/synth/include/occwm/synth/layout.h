#pragma once
// Placement rules: furnishing a room according to its type.
//
// Big pieces first (bed; sofa + coffee table + TV facing it; table with chairs facing it;
// desks with chairs), then storage against walls, a fill phase, then small objects on surfaces and
// the floor. Rules: backs against walls with a 1-5 cm gap; keep-out zones in front of doors (all
// items), in front of windows (items taller than the sill) and in front of wall pieces (items of
// other groups); no two items overlap in 3D (footprint overlap test with clearance where their
// height ranges overlap); floor items lie inside the room.
#include <vector>

#include "occwm/synth/rng.h"
#include "occwm/synth/scene.h"

namespace occwm::synth {

std::vector<Item> furnish(const Room& room, Rng& rng);

// True when any part of a overlaps any part of b in 3D (parts as oriented boxes; a cylinder
// as its bounding square), by more than tol.
bool items_overlap(const Item& a, const Item& b, double tol = 1e-6);

}  // namespace occwm::synth
