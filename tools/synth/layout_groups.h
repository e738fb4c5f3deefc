#pragma once
// Group placement of the layout (private to tools/synth): pieces placed together and kept
// clear together, e.g. a table with its chairs, a desk with its chair and monitor, a sofa with
// its coffee table and the TV facing it, storage along the walls.
#include <Eigen/Core>

#include "layout_planner.h"

namespace occwm::synth::layout {

// A table with min_chairs..max_chairs chairs facing it (office chairs or dining chairs),
// centred near the middle of the room's larger rectangle or anywhere; false when no attempt
// fits the table and min_chairs chairs.
bool place_table_group(Planner& P, const Model& table, int min_chairs, int max_chairs,
                       bool office_chairs, int attempts, bool centred);

// A desk against a wall with a chair in front of it (and maybe a monitor): returns the desk's
// index or -1.
int place_desk_group(Planner& P, double monitor_p);

// Two desks back to back in the open room, each with a chair.
bool place_desk_island(Planner& P);

// A TV facing `front` from the wall opposite the point c (a sofa or a bed), on a stand or
// mounted on the wall.
void place_tv_facing(Planner& P, const Eigen::Vector2d& c, const Eigen::Vector2d& front,
                     double min_dist);

// Sofa (min_w..max_w wide) against a wall, with a coffee table, armchairs and side tables when
// `coffee`, and with probability tv_p a TV facing it.
bool place_sofa_group(Planner& P, double tv_p, double min_w, double max_w, bool coffee);

// n storage pieces against walls: bookshelves with probability shelf_p, else cabinets.
void storage_pieces(Planner& P, int n, double shelf_p);

// n loose chairs (dining, office or armchair), near walls or anywhere.
void extra_chairs(Planner& P, int n);

}  // namespace occwm::synth::layout
