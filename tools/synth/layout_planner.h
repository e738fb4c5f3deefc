#pragma once
// Placement primitives of the layout (private to tools/synth): the Planner holds the items
// placed so far and the keep-out zones, and tries single pieces against walls, on the floor,
// free-standing and on other pieces' surfaces. Group placement is in layout_groups.h, the
// per-room programs in layout_rooms.cpp.
#include <numbers>
#include <optional>
#include <utility>
#include <vector>

#include "occwm/synth/furniture.h"
#include "occwm/synth/rng.h"
#include "occwm/synth/scene.h"

namespace occwm::synth::layout {

inline constexpr double kPi = std::numbers::pi;
inline constexpr double kDeg = kPi / 180.0;
inline constexpr double kGroupClearance = 0.05;  // between pieces of different groups
inline constexpr double kWallGap = 0.03;         // back of a wall piece to the wall

// A zone that items of other groups may not enter if their top is above min_height
// (doors: every item; windows: items taller than the sill; fronts of wall pieces: every item).
struct KeepOut {
  ORect area;
  double min_height = -1.0;
  double max_z = 1e9;  // items entirely above this height are not blocked
  int group = -2;
};

// A part's footprint: an oriented box's rectangle, a cylinder's bounding square.
ORect part_rect(const Part& p);

class Planner {
 public:
  // Registers the keep-out zones of the room's doors and windows.
  Planner(const Room& room, Rng& rng);

  const Room& room() const { return room_; }
  Rng& rng() { return rng_; }
  std::vector<Item>& items() { return items_; }
  int new_group() { return next_group_++; }

  // The rectangle along wall wi between s0 and s1, from n0 to n1 metres into the room.
  ORect wall_rect(int wi, double s0, double s1, double n0, double n1) const;
  const WallSegment& wall(int wi) const { return room_.walls[static_cast<std::size_t>(wi)]; }
  int wall_count() const { return static_cast<int>(room_.walls.size()); }

  // Model placed with its back against wall wi, centred at s along it.
  Item on_wall(const Model& m, int wi, double s, double gap = kWallGap, double z = 0.0) const;

  // Does `it` fit given everything committed plus `pending` (items of the same group)?
  bool fits(const Item& it, int group, const std::vector<Item>& pending = {}) const;

  // Commits items (all assumed to fit) and their keep-out zones.
  void commit(std::vector<Item> group_items, int group, const std::vector<ORect>& fronts);
  // Commits `it` as a group of its own (with a keep-out zone front_clear deep in front of it
  // when front_clear > 0) if it fits; returns its item index, or -1 when it does not fit.
  int commit_single(const Item& it, double front_clear);

  // The zone of depth `depth` in front of an item (its local +y side).
  static ORect front_zone(const Item& it, double depth);

  // A random wall position for a model of width w: a wall long enough, s within it; with
  // probability `corner` the piece goes to one end of the wall.
  std::optional<std::pair<int, double>> random_wall_spot(double w, double corner = 0.3);

  // Tries to put a single wall piece somewhere; returns its index or -1.
  int try_wall_piece(const Model& m, double front_clear, int attempts = 30, double corner = 0.3,
                     double z = 0.0, double gap = kWallGap);

  // Tries to stand a small model on one of item `host`'s surfaces.
  bool try_on_surface(int host, std::size_t surface_index, const Model& m, int attempts = 8);

  // Puts a model on the floor near a wall (loosely turned) or anywhere; returns success.
  bool try_floor(const Model& m, bool near_wall, int attempts = 20);

  // A free-standing piece somewhere in the room, turned to one of the room's axes (with a few
  // degrees of slack); returns its index or -1.
  int try_free(const Model& m, double front_clear, int attempts = 20);

  // Adds `it` standing on item `host` (or on a wall, host = -1) if it collides with nothing
  // but its host. The item joins the host's group.
  bool add_supported(Item it, int host);

 private:
  static bool collide(const Item& a, const Item& b, double clearance);

  const Room& room_;
  Rng& rng_;
  std::vector<Item> items_;
  std::vector<KeepOut> zones_;
  int next_group_ = 0;
};

}  // namespace occwm::synth::layout
