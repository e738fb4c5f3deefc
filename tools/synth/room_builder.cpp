#include "occwm/synth/room_builder.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace occwm::synth {
namespace {

constexpr double kVox = static_cast<double>(kVoxelSize);
constexpr double kSlab = 3 * kVox;  // floor and ceiling slab thickness

// A length snapped to a whole number of voxels.
double snap(double metres) { return std::round(metres / kVox) * kVox; }
int cells(double metres) { return static_cast<int>(std::lround(metres / kVox)); }

struct SizeRange {
  double lo, hi;
};

SizeRange side_range(RoomType t) {
  switch (t) {
    case RoomType::Bedroom:
      return {3.2, 5.6};
    case RoomType::Living:
      return {4.4, 8.0};
    case RoomType::Dining:
      return {3.6, 6.4};
    case RoomType::Office:
      return {3.6, 8.0};
    case RoomType::Kitchen:
      return {3.2, 6.0};
    case RoomType::Meeting:
      return {4.4, 8.0};
    case RoomType::Lounge:
      return {4.4, 8.0};
  }
  return {3.0, 6.0};
}

// Coordinates along and across a wall segment: s from a along the wall, n into the room.
Eigen::Vector2d wall_coords(const WallSegment& w, const Eigen::Vector2d& p) {
  const Eigen::Vector2d d = p - w.a;
  return {d.dot(w.dir()), d.dot(w.inward)};
}

// The box spanned along wall w between s0 and s1 and across it between n0 and n1.
Box2 wall_box(const WallSegment& w, double s0, double s1, double n0, double n1) {
  const Eigen::Vector2d p0 = w.a + w.dir() * s0 + w.inward * n0;
  const Eigen::Vector2d p1 = w.a + w.dir() * s1 + w.inward * n1;
  return {std::min(p0.x(), p1.x()), std::min(p0.y(), p1.y()), std::max(p0.x(), p1.x()),
          std::max(p0.y(), p1.y())};
}

bool add_door(Rng& rng, Room& room) {
  const double t = room.wall_thickness;
  std::vector<double> weights;
  for (const auto& w : room.walls) weights.push_back(w.length() >= 1.7 ? w.length() : 0.0);
  for (int attempt = 0; attempt < 40; ++attempt) {
    const int wi = static_cast<int>(rng.weighted(weights));
    const WallSegment& w = room.walls[static_cast<std::size_t>(wi)];
    const double len = w.length();
    if (len < 1.7) continue;
    Opening d;
    d.wall = wi;
    const double width = snap(rng.uniform(0.8, 1.0));
    d.t0 = snap(rng.uniform(0.32, len - width - 0.32));
    d.t1 = d.t0 + width;
    d.z0 = 0.0;
    d.z1 = std::min(snap(rng.uniform(2.0, 2.32)), room.height - 2 * kVox);
    bool clash = false;
    for (const auto& o : room.doors) {
      if (o.wall == wi && d.t0 < o.t1 + 0.6 && o.t0 < d.t1 + 0.6) clash = true;
    }
    if (clash) continue;
    // The annex: from the outer wall face outwards, a little wider than the door.
    const double before = snap(rng.uniform(0.24, 1.0));
    const double after = snap(rng.uniform(0.24, 1.0));
    const double depth = snap(rng.uniform(1.2, 2.2));
    const Box2 annex = wall_box(w, d.t0 - before, d.t1 + after, -t, -t - depth);
    bool ok = true;
    for (const auto& r : room.rects) ok = ok && !annex.expanded(t - 0.5 * kVox).intersects(r);
    for (const auto& a : room.annexes) {
      ok = ok && !annex.expanded(t + 0.5 * kVox).intersects(a);
    }
    if (!ok) continue;
    room.doors.push_back(d);
    room.annexes.push_back(annex);
    return true;
  }
  return false;
}

void add_windows(Rng& rng, Room& room) {
  std::vector<int> candidates;
  for (std::size_t i = 0; i < room.walls.size(); ++i) {
    bool has_door = false;
    for (const auto& d : room.doors) has_door = has_door || d.wall == static_cast<int>(i);
    if (!has_door && room.walls[i].length() >= 1.5) candidates.push_back(static_cast<int>(i));
  }
  // Shuffle (Fisher-Yates with our own generator).
  for (std::size_t i = candidates.size(); i > 1; --i) {
    const auto j = static_cast<std::size_t>(rng.uniform_int(0, static_cast<int>(i) - 1));
    std::swap(candidates[i - 1], candidates[j]);
  }
  int placed = 0;
  for (int wi : candidates) {
    if (placed >= 3) break;
    if (placed > 0 && !rng.chance(0.2)) continue;
    const double len = room.walls[static_cast<std::size_t>(wi)].length();
    Opening win;
    win.wall = wi;
    const double width = snap(rng.uniform(0.8, std::min(1.6, len - 0.64)));
    win.t0 = snap(rng.uniform(0.32, len - width - 0.32));
    win.t1 = win.t0 + width;
    win.z0 = snap(rng.uniform(0.8, 1.2));
    win.z1 = std::min(win.z0 + snap(rng.uniform(1.0, 1.5)), room.height - 2 * kVox);
    room.windows.push_back(win);
    ++placed;
  }
}

// A bulkhead along a wall, above its doors and windows and above tall furniture (<= 2.2 m).
void add_soffit(Rng& rng, Room& room) {
  const int wi = rng.uniform_int(0, static_cast<int>(room.walls.size()) - 1);
  double lo = 2.24;
  for (const auto& d : room.doors)
    if (d.wall == wi) lo = std::max(lo, d.z1 + kVox);
  for (const auto& w : room.windows)
    if (w.wall == wi) lo = std::max(lo, w.z1 + kVox);
  const double z0 = snap(rng.uniform(lo, lo + 0.16));
  if (z0 > room.height - 2 * kVox) return;
  Soffit s;
  s.wall = wi;
  s.depth = snap(rng.uniform(0.4, 0.9));
  s.z0 = z0;
  room.soffits.push_back(s);
}

double segment_distance(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                        const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (p - (a + ab * t)).norm();
}

}  // namespace

std::string_view room_type_name(RoomType t) {
  switch (t) {
    case RoomType::Bedroom:
      return "bedroom";
    case RoomType::Living:
      return "living";
    case RoomType::Dining:
      return "dining";
    case RoomType::Office:
      return "office";
    case RoomType::Kitchen:
      return "kitchen";
    case RoomType::Meeting:
      return "meeting";
    case RoomType::Lounge:
      return "lounge";
  }
  return "unknown";
}

bool Room::contains(const ORect& r, double margin) const {
  const auto c = r.expanded(margin).corners();
  for (std::size_t e = 0; e < 4; ++e) {
    const Eigen::Vector2d& p = c[e];
    const Eigen::Vector2d& q = c[(e + 1) % 4];
    const int n = std::max(1, static_cast<int>(std::ceil((q - p).norm() / 0.02)));
    for (int s = 0; s <= n; ++s) {
      if (!inside(p + (q - p) * (static_cast<double>(s) / n))) return false;
    }
  }
  return true;
}

double Room::clearance(const Eigen::Vector2d& p) const {
  if (!inside(p)) return 0.0;
  double best = std::numeric_limits<double>::infinity();
  for (const auto& w : walls) best = std::min(best, segment_distance(p, w.a, w.b));
  return best;
}

Box2 Room::bounds() const {
  Box2 b = rects.front();
  for (const auto& r : rects) {
    b = {std::min(b.x0, r.x0), std::min(b.y0, r.y0), std::max(b.x1, r.x1), std::max(b.y1, r.y1)};
  }
  return b;
}

double Room::area() const {
  // The rectangles of an L-shape do not overlap (see build_room).
  double a = 0.0;
  for (const auto& r : rects) a += r.width() * r.depth();
  return a;
}

std::vector<WallSegment> boundary_segments(const std::vector<Box2>& rects) {
  Box2 bb = rects.front();
  for (const auto& r : rects) {
    bb = {std::min(bb.x0, r.x0), std::min(bb.y0, r.y0), std::max(bb.x1, r.x1),
          std::max(bb.y1, r.y1)};
  }
  const int bx = cells(bb.x0), by = cells(bb.y0);
  const int nx = cells(bb.x1) - bx, ny = cells(bb.y1) - by;
  auto in = [&](int i, int j) {
    if (i < 0 || j < 0 || i >= nx || j >= ny) return false;
    const Eigen::Vector2d p((bx + i + 0.5) * kVox, (by + j + 0.5) * kVox);
    for (const auto& r : rects)
      if (r.contains(p)) return true;
    return false;
  };
  std::vector<WallSegment> out;
  // Edges perpendicular to x (faces at x = const), scanning runs along y; then the same for y.
  for (int side = 0; side < 2; ++side) {  // 0: face on the low side of a cell, 1: high side
    for (int i = 0; i < nx; ++i) {
      int run = -1;
      for (int j = 0; j <= ny; ++j) {
        const bool edge = j < ny && in(i, j) && !in(side == 0 ? i - 1 : i + 1, j);
        if (edge && run < 0) run = j;
        if (!edge && run >= 0) {
          const double x = (bx + i + side) * kVox;
          WallSegment w;
          w.a = {x, (by + run) * kVox};
          w.b = {x, (by + j) * kVox};
          w.inward = {side == 0 ? 1.0 : -1.0, 0.0};
          out.push_back(w);
          run = -1;
        }
      }
    }
    for (int j = 0; j < ny; ++j) {
      int run = -1;
      for (int i = 0; i <= nx; ++i) {
        const bool edge = i < nx && in(i, j) && !in(i, side == 0 ? j - 1 : j + 1);
        if (edge && run < 0) run = i;
        if (!edge && run >= 0) {
          const double y = (by + j + side) * kVox;
          WallSegment w;
          w.a = {(bx + run) * kVox, y};
          w.b = {(bx + i) * kVox, y};
          w.inward = {0.0, side == 0 ? 1.0 : -1.0};
          out.push_back(w);
          run = -1;
        }
      }
    }
  }
  return out;
}

Room build_room(Rng& rng, RoomType type) {
  Room room;
  room.type = type;
  const SizeRange sr = side_range(type);
  const double w = snap(rng.uniform(sr.lo, sr.hi));
  const double d = snap(rng.uniform(sr.lo, sr.hi));
  // Most rooms are 2.4-2.7 m high, some up to 3.2 m.
  room.height = snap(rng.chance(0.6) ? rng.uniform(2.4, 2.72) : rng.uniform(2.72, 3.2));
  room.wall_thickness = 3 * kVox;  // 0.24 m: the lattice value inside the 0.2-0.3 m range
  if (w >= 4.0 && d >= 4.0 && rng.chance(0.3)) {
    // L-shape: the bounding box minus one corner, stored as two disjoint rectangles.
    const double cw = snap(w * rng.uniform(0.3, 0.5));
    const double cd = snap(d * rng.uniform(0.3, 0.5));
    const int corner = rng.uniform_int(0, 3);
    const bool cut_hi_x = (corner & 1) != 0, cut_hi_y = (corner & 2) != 0;
    const double yb = cut_hi_y ? d - cd : cd;  // the split line across y
    const Box2 full_strip = cut_hi_y ? Box2{0, 0, w, yb} : Box2{0, yb, w, d};
    const Box2 part_strip = cut_hi_y ? (cut_hi_x ? Box2{0, yb, w - cw, d} : Box2{cw, yb, w, d})
                                     : (cut_hi_x ? Box2{0, 0, w - cw, yb} : Box2{cw, 0, w, yb});
    room.rects = {full_strip, part_strip};
  } else {
    room.rects = {Box2{0, 0, w, d}};
  }
  room.walls = boundary_segments(room.rects);
  add_door(rng, room);
  if (rng.chance(0.35)) add_door(rng, room);
  add_windows(rng, room);
  if (rng.chance(0.2)) add_soffit(rng, room);
  return room;
}

LabelVolume rasterise_structure(const Room& room, double voxel) {
  const double t = room.wall_thickness;
  // Whole voxels of the volume's own size (room dimensions are multiples of 0.08 m, so of any
  // voxel that divides it).
  const auto vcells = [voxel](double metres) {
    return static_cast<int>(std::lround(metres / voxel));
  };
  Box2 bb = room.bounds();
  for (const auto& a : room.annexes) {
    bb = {std::min(bb.x0, a.x0), std::min(bb.y0, a.y0), std::max(bb.x1, a.x1),
          std::max(bb.y1, a.y1)};
  }
  bb = bb.expanded(t + kVox);
  const std::array<int, 3> base{vcells(bb.x0), vcells(bb.y0), -vcells(kSlab)};
  const int top = vcells(room.height + kSlab);
  const std::array<int, 3> dims{vcells(bb.x1) - base[0], vcells(bb.y1) - base[1], top - base[2]};
  LabelVolume vol(dims, base, kEmpty, voxel);
  const auto floor_l = to_u8(Label::Floor), ceil_l = to_u8(Label::Ceiling);
  const auto wall_l = to_u8(Label::Wall), win_l = to_u8(Label::Window);
  const int k_floor = -base[2];                      // first voxel above the floor surface
  const int k_ceil = vcells(room.height) - base[2];  // first voxel of the ceiling slab
  for (int i = 0; i < dims[0]; ++i) {
    for (int j = 0; j < dims[1]; ++j) {
      const Eigen::Vector3d c3 = vol.centre(i, j, 0);
      const Eigen::Vector2d p(c3.x(), c3.y());
      const std::size_t col = vol.index(i, j, 0);
      auto* column = vol.labels.data() + col;
      if (room.inside(p) || room.inside_annex(p)) {
        for (int k = 0; k < k_floor; ++k) column[k] = floor_l;
        for (int k = k_ceil; k < dims[2]; ++k) column[k] = ceil_l;
        for (const auto& s : room.soffits) {
          const WallSegment& w = room.walls[static_cast<std::size_t>(s.wall)];
          const Eigen::Vector2d wc = wall_coords(w, p);
          if (room.inside(p) && wc.x() > 0 && wc.x() < w.length() && wc.y() > 0 &&
              wc.y() < s.depth) {
            for (int k = vcells(s.z0) - base[2]; k < k_ceil; ++k) column[k] = ceil_l;
          }
        }
        continue;
      }
      bool near = false;
      for (const auto& r : room.rects) near = near || r.expanded(t).contains(p);
      for (const auto& r : room.annexes) near = near || r.expanded(t).contains(p);
      if (!near) continue;
      for (int k = 0; k < dims[2]; ++k) column[k] = wall_l;
      for (const auto& d : room.doors) {
        const Eigen::Vector2d wc = wall_coords(room.walls[static_cast<std::size_t>(d.wall)], p);
        if (wc.x() > d.t0 && wc.x() < d.t1 && wc.y() < 0.0 && wc.y() > -t) {
          for (int k = 0; k < k_floor; ++k) column[k] = floor_l;
          const int kz = vcells(d.z1) - base[2];
          for (int k = k_floor; k < kz; ++k) column[k] = kEmpty;
        }
      }
      for (const auto& win : room.windows) {
        const Eigen::Vector2d wc = wall_coords(room.walls[static_cast<std::size_t>(win.wall)], p);
        if (wc.x() > win.t0 && wc.x() < win.t1 && wc.y() < 0.0 && wc.y() > -t) {
          const int k0 = vcells(win.z0) - base[2], k1 = vcells(win.z1) - base[2];
          for (int k = k0; k < k1; ++k) column[k] = win_l;
        }
      }
    }
  }
  return vol;
}

}  // namespace occwm::synth
