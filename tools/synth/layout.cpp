#include "occwm/synth/layout.h"

// The layout is split by concept: layout_planner (placement primitives, collision and keep-out
// rules), layout_groups (pieces placed together), layout_rooms (per-room programs and the fill
// phase), layout_objects (small objects on surfaces and the floor).
#include "layout_objects.h"
#include "layout_planner.h"
#include "layout_rooms.h"
#include "occwm/synth/furniture.h"

namespace occwm::synth {

bool items_overlap(const Item& a, const Item& b, double tol) {
  for (const Part& p : a.parts) {
    for (const Part& q : b.parts) {
      const double pz0 = p.centre.z() - p.half.z(), pz1 = p.centre.z() + p.half.z();
      const double qz0 = q.centre.z() - q.half.z(), qz1 = q.centre.z() + q.half.z();
      if (!(pz0 < qz1 - tol && qz0 < pz1 - tol)) continue;
      if (overlaps(layout::part_rect(p), layout::part_rect(q), tol)) return true;
    }
  }
  return false;
}

std::vector<Item> furnish(const Room& room, Rng& rng) {
  layout::Planner P(room, rng);
  layout::furnish_room_type(P);
  layout::fill_room(P, rng.uniform(0.4, 0.55));
  if (rng.chance(0.5)) P.try_floor(make_plant(rng, true), true);
  layout::scatter_objects(P);
  return std::move(P.items());
}

}  // namespace occwm::synth
