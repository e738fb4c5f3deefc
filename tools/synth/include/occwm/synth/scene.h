#pragma once
// The procedural world of one scene: a room (floor plan, walls, doors, windows) and the
// furniture in it, described by primitives before they are rasterised into a label volume.
//
// World frame: metres, z up, the floor surface at z = 0, the main room's bounding box starting
// at (0, 0). All room dimensions are multiples of the voxel size so walls fall on voxel faces.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "occwm/synth/shapes.h"

namespace occwm::synth {

enum class RoomType : int { Bedroom = 0, Living, Dining, Office, Kitchen, Meeting, Lounge };
inline constexpr int kNumRoomTypes = 7;
std::string_view room_type_name(RoomType t);

// One straight piece of the main room's inner wall face, from a to b, with the unit normal
// pointing into the room.
struct WallSegment {
  Eigen::Vector2d a{0, 0}, b{0, 0};
  Eigen::Vector2d inward{0, 0};
  [[nodiscard]] double length() const { return (b - a).norm(); }
  [[nodiscard]] Eigen::Vector2d dir() const { return (b - a) / length(); }
  [[nodiscard]] Eigen::Vector2d at(double t) const { return a + dir() * t; }
};

// A hole in a wall: along segment `wall` from t0 to t1 metres (measured from its point a),
// between heights z0 and z1.
struct Opening {
  int wall = 0;
  double t0 = 0, t1 = 0;
  double z0 = 0, z1 = 0;
};

// A dropped ceiling section (bulkhead over a kitchen run, a duct box) along one wall: from the
// wall face `depth` metres into the room, from z0 up to the ceiling, labelled ceiling.
struct Soffit {
  int wall = 0;
  double depth = 0.5;
  double z0 = 2.3;
};

struct Room {
  RoomType type = RoomType::Bedroom;
  std::vector<Box2> rects;    // floor area of the main room: a union of 1 or 2 rectangles
  std::vector<Box2> annexes;  // small closed spaces (corridor, next room) behind doors
  double height = 2.6;        // floor to ceiling
  double wall_thickness = 0.24;
  std::vector<WallSegment> walls;
  std::vector<Opening> doors;
  std::vector<Opening> windows;  // labelled window; glass is treated as a solid surface
  std::vector<Soffit> soffits;

  [[nodiscard]] bool inside(const Eigen::Vector2d& p) const {
    for (const auto& r : rects)
      if (r.contains(p)) return true;
    return false;
  }
  [[nodiscard]] bool inside_annex(const Eigen::Vector2d& p) const {
    for (const auto& r : annexes)
      if (r.contains(p)) return true;
    return false;
  }
  // True when the whole rectangle lies inside the main room with `margin` to spare
  // (its outline is sampled every 2 cm; rooms are unions of axis-aligned boxes).
  [[nodiscard]] bool contains(const ORect& r, double margin = 0.0) const;
  // Distance from p to the nearest point outside the main room (0 when p is outside).
  [[nodiscard]] double clearance(const Eigen::Vector2d& p) const;
  [[nodiscard]] Box2 bounds() const;
  [[nodiscard]] double area() const;
};

// A rasterisable solid: an oriented box (yaw about z) or a vertical cylinder.
struct Part {
  enum class Shape : std::uint8_t { Box, Cylinder };
  Shape shape = Shape::Box;
  Eigen::Vector3d centre{0, 0, 0};  // world
  Eigen::Vector3d half{0, 0, 0};    // box half sizes; cylinder: x = radius, z = half height
  double yaw = 0.0;
  std::uint8_t label = 0;
};

// Where small objects may stand: a rectangle at height z with free height above it.
struct Surface {
  ORect area;
  double z = 0.0;
  double free_height = 0.5;
};

struct Item {
  std::string kind;        // "chair", "dining_table", "book", ...
  std::uint8_t label = 0;  // main class (parts may carry others, e.g. a TV on its stand)
  ORect footprint;         // world
  double z0 = 0.0, z1 = 0.0;
  std::vector<Part> parts;
  std::vector<Surface> surfaces;
  int group = -1;    // items placed together (desk and its chair) share a group
  int support = -1;  // index of the item this one stands on, -1 for the floor or a wall
};

struct Scene {
  Room room;
  std::vector<Item> items;
};

}  // namespace occwm::synth
