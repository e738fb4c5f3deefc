#pragma once
// Per-room programs of the layout (private to tools/synth): what each room type gets first
// (bed; sofa group; dining set; desks; kitchen runs; meeting table; lounge seating) and the fill
// phase that adds pieces suited to the room type until the floor is cluttered enough.
#include "layout_planner.h"

namespace occwm::synth::layout {

// The room type's program: its key pieces, then storage and loose chairs.
void furnish_room_type(Planner& P);

// Adds pieces that suit the room type until `target` of the floor is covered (ScanNet rooms are
// cluttered: floor and walls are largely hidden behind furniture) or attempts run out.
void fill_room(Planner& P, double target);

}  // namespace occwm::synth::layout
