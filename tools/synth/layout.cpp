#include "occwm/synth/layout.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>

#include "occwm/synth/furniture.h"

namespace occwm::synth {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;
constexpr double kGroupClearance = 0.05;  // between pieces of different groups
constexpr double kWallGap = 0.03;         // back of a wall piece to the wall

// A zone that items of other groups may not enter if their top is above min_height
// (doors: every item; windows: items taller than the sill; fronts of wall pieces: every item).
struct KeepOut {
  ORect area;
  double min_height = -1.0;
  double max_z = 1e9;  // items entirely above this height are not blocked
  int group = -2;
};

ORect part_rect(const Part& p) {
  if (p.shape == Part::Shape::Cylinder)
    return ORect{{p.centre.x(), p.centre.y()}, {p.half.x(), p.half.x()}, 0.0};
  return ORect{{p.centre.x(), p.centre.y()}, {p.half.x(), p.half.y()}, p.yaw};
}

class Planner {
 public:
  Planner(const Room& room, Rng& rng) : room_(room), rng_(rng) {
    for (const auto& d : room.doors) {
      zones_.push_back({wall_rect(d.wall, d.t0 - 0.15, d.t1 + 0.15, 0.0, 1.0), -1.0, 1e9, -2});
    }
    for (const auto& w : room.windows) {
      zones_.push_back(
          {wall_rect(w.wall, w.t0 - 0.05, w.t1 + 0.05, 0.0, 0.7), w.z0 - 0.02, w.z1, -2});
    }
  }

  const Room& room() const { return room_; }
  Rng& rng() { return rng_; }
  std::vector<Item>& items() { return items_; }
  int new_group() { return next_group_++; }

  // The rectangle along wall wi between s0 and s1, from n0 to n1 metres into the room.
  ORect wall_rect(int wi, double s0, double s1, double n0, double n1) const {
    const WallSegment& w = wall(wi);
    const Eigen::Vector2d c = w.at(0.5 * (s0 + s1)) + w.inward * (0.5 * (n0 + n1));
    return ORect{c, {0.5 * (s1 - s0), 0.5 * (n1 - n0)}, yaw_facing(w.inward)};
  }
  const WallSegment& wall(int wi) const { return room_.walls[static_cast<std::size_t>(wi)]; }
  int wall_count() const { return static_cast<int>(room_.walls.size()); }

  // Model placed with its back against wall wi, centred at s along it.
  Item on_wall(const Model& m, int wi, double s, double gap = kWallGap, double z = 0.0) const {
    const WallSegment& w = wall(wi);
    return place(m, w.at(s) + w.inward * (gap + 0.5 * m.depth), yaw_facing(w.inward), z);
  }

  // Does `it` fit given everything committed plus `pending` (items of the same group)?
  bool fits(const Item& it, int group, const std::vector<Item>& pending = {}) const {
    if (!room_.contains(it.footprint, 0.01)) return false;
    for (const auto& p : items_) {
      if (collide(it, p, p.group == group ? 0.01 : kGroupClearance)) return false;
    }
    for (const auto& p : pending) {
      if (collide(it, p, 0.01)) return false;
    }
    for (const auto& z : zones_) {
      if (z.group == group) continue;
      if (it.z1 > z.min_height && it.z0 < z.max_z && overlaps(it.footprint, z.area)) return false;
    }
    return true;
  }

  // Commits items (all assumed to fit) and their keep-out zones.
  void commit(std::vector<Item> group_items, int group, const std::vector<ORect>& fronts) {
    for (auto& it : group_items) {
      it.group = group;
      items_.push_back(std::move(it));
    }
    for (const auto& f : fronts) zones_.push_back({f, -1.0, 1e9, group});
  }

  // The zone of depth `depth` in front of an item (its local +y side).
  static ORect front_zone(const Item& it, double depth) {
    const ORect& f = it.footprint;
    return ORect{f.c + f.axis_y() * (f.half.y() + 0.5 * depth), {f.half.x(), 0.5 * depth}, f.yaw};
  }

  // A random wall position for a model of width w: a wall long enough, s within it; with
  // probability `corner` the piece goes to one end of the wall.
  std::optional<std::pair<int, double>> random_wall_spot(double w, double corner = 0.3) {
    std::vector<double> weights;
    for (const auto& s : room_.walls) weights.push_back(s.length() >= w + 0.06 ? s.length() : 0.0);
    double total = 0.0;
    for (double x : weights) total += x;
    if (total <= 0.0) return std::nullopt;
    const int wi = static_cast<int>(rng_.weighted(weights));
    const double len = wall(wi).length();
    const double lo = 0.5 * w + 0.03, hi = len - 0.5 * w - 0.03;
    double s = rng_.uniform(lo, hi);
    if (rng_.chance(corner)) s = rng_.chance(0.5) ? lo : hi;
    return std::make_pair(wi, s);
  }

  // Tries to put a single wall piece somewhere; returns its index or -1.
  int try_wall_piece(const Model& m, double front_clear, int attempts = 30, double corner = 0.3,
                     double z = 0.0, double gap = kWallGap) {
    for (int a = 0; a < attempts; ++a) {
      auto spot = random_wall_spot(m.width, corner);
      if (!spot) return -1;
      Item it = on_wall(m, spot->first, spot->second, gap, z);
      const int g = next_group_;
      if (!fits(it, g)) continue;
      std::vector<ORect> fronts;
      if (front_clear > 0) fronts.push_back(front_zone(it, front_clear));
      commit({it}, new_group(), fronts);
      return static_cast<int>(items_.size()) - 1;
    }
    return -1;
  }

  // Tries to stand a small model on one of item `host`'s surfaces.
  bool try_on_surface(int host, std::size_t surface_index, const Model& m, int attempts = 8) {
    const Surface s = items_[static_cast<std::size_t>(host)].surfaces[surface_index];
    if (m.height > s.free_height) return false;
    for (int a = 0; a < attempts; ++a) {
      const double turn = rng_.uniform_int(0, 3) * 0.5 * kPi + rng_.uniform(-15, 15) * kDeg;
      const ORect probe{{0, 0}, {0.5 * m.width, 0.5 * m.depth}, turn};
      const Box2 b = probe.bounds();
      const double mx = s.area.half.x() + b.x0, my = s.area.half.y() + b.y0;
      if (mx < 0 || my < 0) return false;
      const Eigen::Vector2d local(rng_.uniform(-mx, mx), rng_.uniform(-my, my));
      const Eigen::Vector2d c = s.area.c + rotate2(local, s.area.yaw);
      if (add_supported(place(m, c, s.area.yaw + turn, s.z), host)) return true;
    }
    return false;
  }

  // Puts a model on the floor near a wall (loosely turned) or anywhere; returns success.
  bool try_floor(const Model& m, bool near_wall, int attempts = 20) {
    const Box2 bb = room_.bounds();
    for (int a = 0; a < attempts; ++a) {
      Item it;
      if (near_wall) {
        auto spot = random_wall_spot(m.width, 0.4);
        if (!spot) return false;
        const WallSegment& w = wall(spot->first);
        const double reach = 0.5 * std::hypot(m.width, m.depth) + rng_.uniform(0.02, 0.12);
        it = place(m, w.at(spot->second) + w.inward * reach,
                   yaw_facing(w.inward) + rng_.uniform(-25, 25) * kDeg);
      } else {
        const Eigen::Vector2d c(rng_.uniform(bb.x0, bb.x1), rng_.uniform(bb.y0, bb.y1));
        it = place(m, c, rng_.uniform(0, 2 * kPi));
      }
      const int g = next_group_;
      if (!fits(it, g)) continue;
      commit({it}, new_group(), {});
      return true;
    }
    return false;
  }

  // A free-standing piece somewhere in the room, turned to one of the room's axes (with a few
  // degrees of slack); returns its index or -1.
  int try_free(const Model& m, double front_clear, int attempts = 20) {
    const Box2 bb = room_.bounds();
    for (int a = 0; a < attempts; ++a) {
      const Eigen::Vector2d c(rng_.uniform(bb.x0, bb.x1), rng_.uniform(bb.y0, bb.y1));
      const double yaw = rng_.uniform_int(0, 3) * 0.5 * kPi + rng_.uniform(-5, 5) * kDeg;
      Item it = place(m, c, yaw);
      const int g = next_group_;
      if (!fits(it, g)) continue;
      std::vector<ORect> fronts;
      if (front_clear > 0) fronts.push_back(front_zone(it, front_clear));
      commit({it}, new_group(), fronts);
      return static_cast<int>(items_.size()) - 1;
    }
    return -1;
  }

  // Adds `it` standing on item `host` (or on a wall, host = -1) if it collides with nothing
  // but its host. The item joins the host's group.
  bool add_supported(Item it, int host) {
    for (std::size_t i = 0; i < items_.size(); ++i) {
      if (static_cast<int>(i) == host) continue;
      if (collide(it, items_[i], 0.01)) return false;
    }
    it.support = host;
    if (host >= 0) it.group = items_[static_cast<std::size_t>(host)].group;
    items_.push_back(std::move(it));
    return true;
  }

 private:
  static bool collide(const Item& a, const Item& b, double clearance) {
    if (!(a.z0 < b.z1 - 1e-6 && b.z0 < a.z1 - 1e-6)) return false;
    return overlaps(a.footprint.expanded(clearance), b.footprint);
  }

  const Room& room_;
  Rng& rng_;
  std::vector<Item> items_;
  std::vector<KeepOut> zones_;
  int next_group_ = 0;
};

// ---- Groups ----------------------------------------------------------------------------------

// A table with chairs facing it. Chairs sit outside the table's footprint (pulled out 6-30 cm)
// so no part interpenetrates. Returns false when fewer than min_chairs fit.
bool place_table_group(Planner& P, const Model& table, int min_chairs, int max_chairs,
                       bool office_chairs, int attempts, bool centred) {
  Rng& rng = P.rng();
  const Box2 bb = P.room().bounds();
  const Box2 room_rect = P.room().rects.front();
  for (int a = 0; a < attempts; ++a) {
    Eigen::Vector2d c;
    if (centred) {
      // Near the middle of the larger rectangle of the room.
      const Box2& r =
          P.room().rects.size() > 1 && P.room().rects[1].width() * P.room().rects[1].depth() >
                                           room_rect.width() * room_rect.depth()
              ? P.room().rects[1]
              : room_rect;
      c = {0.5 * (r.x0 + r.x1) + rng.uniform(-0.25, 0.25) * r.width(),
           0.5 * (r.y0 + r.y1) + rng.uniform(-0.25, 0.25) * r.depth()};
    } else {
      c = {rng.uniform(bb.x0, bb.x1), rng.uniform(bb.y0, bb.y1)};
    }
    // Long side along the room's long side, mostly.
    const bool along_x = (bb.width() >= bb.depth()) == rng.chance(0.8);
    const double yaw = (along_x ? 0.0 : 0.5 * kPi) + rng.uniform(-4, 4) * kDeg;
    const int g = -100 - a;  // provisional group id, replaced at commit
    Item t = place(table, c, yaw);
    if (!P.fits(t, g)) continue;
    std::vector<Item> group{t};
    // Seat positions: along both long sides, and at the ends if the table is deep enough.
    struct Seat {
      Eigen::Vector2d local;  // table frame, position of the table edge point
      Eigen::Vector2d out;    // outward normal (table frame)
    };
    std::vector<Seat> seats;
    const double w = table.width, d = table.depth;
    const bool round = table.kind == "round_table";
    if (round) {
      const int n = rng.uniform_int(std::max(min_chairs, 3), std::max(min_chairs, max_chairs));
      const double phase = rng.uniform(0, 2 * kPi);
      for (int i = 0; i < n; ++i) {
        const double ang = phase + 2 * kPi * i / n;
        const Eigen::Vector2d o(std::cos(ang), std::sin(ang));
        seats.push_back({o * (0.5 * w), o});
      }
    } else {
      const int per_side = std::clamp(static_cast<int>((w - 0.1) / 0.62), 1, 5);
      for (int s = -1; s <= 1; s += 2) {
        for (int i = 0; i < per_side; ++i) {
          const double x = -0.5 * w + w * (i + 0.5) / per_side;
          seats.push_back({{x, s * 0.5 * d}, {0.0, static_cast<double>(s)}});
        }
      }
      if (d >= 0.75) {
        for (int s = -1; s <= 1; s += 2)
          seats.push_back({{s * 0.5 * w, 0.0}, {static_cast<double>(s), 0.0}});
      }
    }
    // Random subset in random order, up to max_chairs.
    for (std::size_t i = seats.size(); i > 1; --i) {
      std::swap(seats[i - 1],
                seats[static_cast<std::size_t>(rng.uniform_int(0, static_cast<int>(i) - 1))]);
    }
    const Model chair_model = office_chairs ? make_office_chair(rng) : make_chair(rng);
    int placed = 0;
    for (const auto& seat : seats) {
      if (placed >= max_chairs) break;
      const double pull = rng.uniform(0.08, 0.3);
      const double jitter = rng.uniform(-10, 10) * kDeg;
      // Chair half-diagonal grows with jitter; push out far enough to clear the table.
      const double reach =
          0.5 * chair_model.depth + pull + 0.5 * chair_model.width * std::abs(std::sin(jitter));
      const Eigen::Vector2d pos_local = seat.local + seat.out * reach;
      const Eigen::Vector2d pos = c + rotate2(pos_local, yaw);
      const Eigen::Vector2d facing = rotate2(-seat.out, yaw);
      Item ch = place(chair_model, pos, yaw_facing(facing) + jitter);
      if (!P.fits(ch, g, group)) continue;
      group.push_back(ch);
      ++placed;
    }
    if (placed < min_chairs) continue;
    const int gid = P.new_group();
    ORect zone = t.footprint.expanded(0.7);
    P.commit(group, gid, {zone});
    return true;
  }
  return false;
}

// A desk against a wall with a chair in front of it (and maybe a monitor): returns the desk's
// index or -1.
int place_desk_group(Planner& P, double monitor_p) {
  Rng& rng = P.rng();
  const Model desk = make_desk(rng);
  const Model chair = rng.chance(0.8) ? make_office_chair(rng) : make_chair(rng);
  for (int a = 0; a < 30; ++a) {
    auto spot = P.random_wall_spot(desk.width, 0.35);
    if (!spot) return -1;
    const int g = -50;
    Item dk = P.on_wall(desk, spot->first, spot->second);
    if (!P.fits(dk, g)) continue;
    const ORect& f = dk.footprint;
    const double jitter = rng.uniform(-25, 25) * kDeg;
    const double reach = f.half.y() + 0.5 * chair.depth + rng.uniform(0.06, 0.35) +
                         0.5 * chair.width * std::abs(std::sin(jitter));
    const Eigen::Vector2d pos = f.c + f.axis_y() * reach + f.axis_x() * rng.uniform(-0.2, 0.2);
    Item ch = place(chair, pos, f.yaw + kPi + jitter);
    std::vector<Item> group{dk};
    if (P.fits(ch, g, group)) group.push_back(ch);
    const int gid = P.new_group();
    P.commit(group, gid, {Planner::front_zone(dk, 0.9)});
    const int idx = static_cast<int>(P.items().size() - group.size());
    if (rng.chance(monitor_p)) {
      // Monitor at the back of the desk, facing the chair.
      const Item& d = P.items()[static_cast<std::size_t>(idx)];
      const Model mon = make_monitor(rng);
      const double off = rng.uniform(-0.25, 0.25) * d.footprint.half.x();
      Item m = place(mon,
                     d.footprint.c + d.footprint.axis_x() * off +
                         d.footprint.axis_y() * (-d.footprint.half.y() + 0.14),
                     d.footprint.yaw, d.z1);
      P.add_supported(m, idx);
    }
    return idx;
  }
  return -1;
}

// Two desks back to back in the open room, each with a chair.
bool place_desk_island(Planner& P) {
  Rng& rng = P.rng();
  const Model desk = make_desk(rng);
  const Model chair = make_office_chair(rng);
  const Box2 bb = P.room().bounds();
  for (int a = 0; a < 25; ++a) {
    const Eigen::Vector2d c(rng.uniform(bb.x0, bb.x1), rng.uniform(bb.y0, bb.y1));
    const double yaw = rng.uniform_int(0, 3) * 0.5 * kPi + rng.uniform(-3, 3) * kDeg;
    const Eigen::Vector2d ay = rotate2({0.0, 1.0}, yaw);
    const int g = -55;
    std::vector<Item> group;
    bool ok = true;
    for (int side = -1; side <= 1 && ok; side += 2) {
      // Desk fronts face away from the island's spine.
      Item d = place(desk, c + ay * side * (0.5 * desk.depth + 0.01), yaw + (side < 0 ? kPi : 0.0));
      ok = P.fits(d, g, group);
      if (ok) group.push_back(d);
    }
    if (!ok) continue;
    for (int side = -1; side <= 1; side += 2) {
      if (!rng.chance(0.85)) continue;
      const double jitter = rng.uniform(-20, 20) * kDeg;
      const double reach = desk.depth + 0.5 * chair.depth + rng.uniform(0.08, 0.3) +
                           0.5 * chair.width * std::abs(std::sin(jitter));
      Item ch = place(chair, c + ay * side * reach, yaw + (side > 0 ? kPi : 0.0) + jitter);
      if (P.fits(ch, g, group)) group.push_back(ch);
    }
    std::vector<ORect> zones;
    for (int s2 = 0; s2 < 2; ++s2)
      zones.push_back(Planner::front_zone(group[static_cast<std::size_t>(s2)], 0.9));
    P.commit(group, P.new_group(), zones);
    return true;
  }
  return false;
}

// ---- Room programs -----------------------------------------------------------------------------

// A TV facing `front` from the wall opposite the point c (a sofa or a bed), on a stand or
// mounted on the wall.
void place_tv_facing(Planner& P, const Eigen::Vector2d& c, const Eigen::Vector2d& front,
                     double min_dist) {
  Rng& rng = P.rng();
  for (int w2 = 0; w2 < P.wall_count(); ++w2) {
    const WallSegment& ws = P.wall(w2);
    if (ws.inward.dot(front) > -0.99) continue;
    const Eigen::Vector2d rel = c - ws.a;
    const double proj = rel.dot(ws.dir());
    const double dist = rel.dot(ws.inward);
    if (dist < min_dist || proj < 0.4 || proj > ws.length() - 0.4) continue;
    const bool mounted = rng.chance(0.35);
    const Model stand = make_tv_stand(rng);
    const Model tv = make_tv(rng, !mounted);
    if (stand.width + 0.1 > ws.length()) continue;
    const double sp =
        std::clamp(proj, 0.5 * stand.width + 0.05, ws.length() - 0.5 * stand.width - 0.05);
    const int tg = -71;
    Item st = P.on_wall(stand, w2, sp);
    if (mounted) {
      Item tvi = P.on_wall(tv, w2, sp, 0.02, rng.uniform(1.0, 1.25));
      if (!P.fits(tvi, tg)) return;
      std::vector<Item> g2{tvi};
      if (rng.chance(0.5) && P.fits(st, tg, g2)) g2.push_back(st);
      P.commit(g2, P.new_group(), {Planner::front_zone(g2.back(), 0.6)});
    } else {
      if (!P.fits(st, tg)) return;
      P.commit({st}, P.new_group(), {Planner::front_zone(st, 0.6)});
      const int host = static_cast<int>(P.items().size()) - 1;
      P.add_supported(place(tv, st.footprint.c, st.footprint.yaw, st.z1), host);
    }
    return;
  }
}

// Sofa against a wall with a coffee table in front, maybe armchairs and side tables, and maybe
// a TV on the opposite wall facing it.
bool place_sofa_group(Planner& P, double tv_p, double min_w, double max_w, bool coffee) {
  Rng& rng = P.rng();
  for (int a = 0; a < 40; ++a) {
    const double width = rng.uniform(min_w, max_w);
    const Model sofa = make_sofa(rng, width);
    auto spot = P.random_wall_spot(width + 0.2, 0.15);
    if (!spot) continue;
    const auto [wi, s] = *spot;
    const int g = -70;
    Item so = P.on_wall(sofa, wi, s);
    if (!P.fits(so, g)) continue;
    std::vector<Item> group{so};
    const ORect f = so.footprint;
    ORect zone = Planner::front_zone(so, 0.6);
    if (coffee) {
      const Model ct = make_coffee_table(rng);
      const double gap = rng.uniform(0.35, 0.5);
      Item t = place(ct, f.c + f.axis_y() * (f.half.y() + gap + 0.5 * ct.depth), f.yaw);
      if (!P.fits(t, g, group)) continue;
      group.push_back(t);
      // Armchairs beside the coffee table, facing it.
      const int arms = rng.uniform_int(0, 2);
      for (int i = 0; i < arms; ++i) {
        const double side = i == 0 ? (rng.chance(0.5) ? 1.0 : -1.0) : -1.0;
        const Model ac = make_armchair(rng);
        const Eigen::Vector2d pos =
            t.footprint.c +
            t.footprint.axis_x() * side * (t.footprint.half.x() + 0.45 + 0.5 * ac.depth);
        Item c =
            place(ac, pos, yaw_facing(-t.footprint.axis_x() * side) + rng.uniform(-15, 15) * kDeg);
        if (P.fits(c, g, group)) group.push_back(c);
      }
      zone = t.footprint.expanded(0.45);
    }
    // Side tables at the sofa's ends.
    for (int side = -1; side <= 1; side += 2) {
      if (!rng.chance(0.5)) continue;
      const Model st = make_side_table(rng);
      const double ss = s + side * (0.5 * width + 0.08 + 0.5 * st.width);
      if (ss < 0.5 * st.width || ss > P.wall(wi).length() - 0.5 * st.width) continue;
      Item it = P.on_wall(st, wi, ss);
      if (P.fits(it, g, group)) group.push_back(it);
    }
    P.commit(group, P.new_group(), {zone});
    if (rng.chance(tv_p)) place_tv_facing(P, f.c, f.axis_y(), 2.0);
    return true;
  }
  return false;
}

void storage_pieces(Planner& P, int n, double shelf_p) {
  Rng& rng = P.rng();
  for (int i = 0; i < n; ++i) {
    const double r = rng.uniform();
    if (r < shelf_p) {
      P.try_wall_piece(make_bookshelf(rng, 1.2), 0.5, 30, 0.4);
    } else if (r < shelf_p + 0.35 * (1 - shelf_p)) {
      P.try_wall_piece(make_cabinet(rng, "cabinet", rng.uniform(0.6, 1.8), rng.uniform(0.4, 0.6),
                                    rng.uniform(0.7, 1.1)),
                       0.5, 30, 0.4);
    } else if (r < shelf_p + 0.65 * (1 - shelf_p)) {
      P.try_wall_piece(make_cabinet(rng, "tall_cabinet", rng.uniform(0.6, 1.2),
                                    rng.uniform(0.4, 0.6), rng.uniform(1.6, 2.1)),
                       0.5, 30, 0.5);
    } else {
      P.try_wall_piece(make_cabinet(rng, "low_cabinet", rng.uniform(0.8, 2.0),
                                    rng.uniform(0.35, 0.5), rng.uniform(0.45, 0.8)),
                       0.5, 30, 0.3);
    }
  }
}

void extra_chairs(Planner& P, int n) {
  Rng& rng = P.rng();
  for (int i = 0; i < n; ++i) {
    const double r = rng.uniform();
    P.try_floor(r < 0.5 ? make_chair(rng) : (r < 0.8 ? make_office_chair(rng) : make_armchair(rng)),
                rng.chance(0.6), 12);
  }
}

void furnish_bedroom(Planner& P) {
  Rng& rng = P.rng();
  const bool dbl = P.room().area() > 11.0 && rng.chance(0.85);
  const Model bed = make_bed(rng, dbl);
  for (int a = 0; a < 40; ++a) {
    auto spot = P.random_wall_spot(bed.width + 0.1, 0.15);
    if (!spot) break;
    const auto [wi, s0] = *spot;
    const double len = P.wall(wi).length();
    const double s = a < 20 ? std::clamp(0.5 * len + rng.uniform(-0.25, 0.25) * len,
                                         0.5 * bed.width + 0.05, len - 0.5 * bed.width - 0.05)
                            : s0;
    const int g = -60;
    Item b = P.on_wall(bed, wi, s);
    if (!P.fits(b, g)) continue;
    std::vector<Item> group{b};
    const Model ns = make_nightstand(rng);
    for (int side = -1; side <= 1; side += 2) {
      if (!rng.chance(dbl ? 0.85 : 0.6)) continue;
      const double sn = s + side * (0.5 * bed.width + 0.06 + 0.5 * ns.width);
      if (sn < 0.5 * ns.width || sn > len - 0.5 * ns.width) continue;
      Item n = P.on_wall(ns, wi, sn);
      if (P.fits(n, g, group)) group.push_back(n);
    }
    const ORect& f = b.footprint;
    ORect zone{f.c + f.axis_y() * 0.3, {f.half.x() + 0.5, f.half.y() + 0.3}, f.yaw};
    P.commit(group, P.new_group(), {zone});
    if (rng.chance(0.1)) place_tv_facing(P, f.c, f.axis_y(), 1.8);
    break;
  }
  // Hotel and dorm rooms: a second bed.
  if (P.room().area() > 14.0 && rng.chance(0.4)) {
    const Model bed2 = make_bed(rng, rng.chance(0.4));
    for (int a = 0; a < 20; ++a) {
      auto spot = P.random_wall_spot(bed2.width + 0.1, 0.3);
      if (!spot) break;
      Item b = P.on_wall(bed2, spot->first, spot->second);
      if (!P.fits(b, -61)) continue;
      const ORect& f = b.footprint;
      P.commit({b}, P.new_group(),
               {ORect{f.c + f.axis_y() * 0.3, {f.half.x() + 0.5, f.half.y() + 0.3}, f.yaw}});
      break;
    }
  }
  if (rng.chance(0.85)) P.try_wall_piece(make_wardrobe(rng), 0.7, 30, 0.5);
  if (rng.chance(0.3)) P.try_wall_piece(make_wardrobe(rng), 0.7, 30, 0.5);
  if (rng.chance(0.7)) P.try_wall_piece(make_dresser(rng), 0.5);
  if (rng.chance(0.6)) place_desk_group(P, 0.2);
  if (rng.chance(0.15)) place_sofa_group(P, 0.0, 1.2, 1.7, false);
  storage_pieces(P, rng.uniform_int(0, 2), 0.5);
  extra_chairs(P, rng.uniform_int(1, 3));
}

void furnish_living(Planner& P) {
  Rng& rng = P.rng();
  place_sofa_group(P, 0.4, 1.7, 2.5, true);
  if (rng.chance(0.55)) place_sofa_group(P, 0.0, 1.4, 2.2, false);
  if (rng.chance(0.5)) {
    place_table_group(P,
                      make_table(rng, "dining_table", rng.uniform(1.0, 1.6),
                                 rng.uniform(0.75, 0.95), rng.uniform(0.72, 0.77)),
                      2, 4, false, 20, false);
  }
  storage_pieces(P, rng.uniform_int(1, 4), 0.4);
  extra_chairs(P, rng.uniform_int(1, 3));
  if (rng.chance(0.4)) P.try_floor(make_floor_lamp(rng), true);
}

void furnish_dining(Planner& P) {
  Rng& rng = P.rng();
  const bool round = rng.chance(0.25);
  const Model table = round ? make_round_table(rng, rng.uniform(0.9, 1.25))
                            : make_table(rng, "dining_table", rng.uniform(1.2, 1.9),
                                         rng.uniform(0.8, 1.0), rng.uniform(0.72, 0.77));
  if (!place_table_group(P, table, 3, 6, false, 40, true)) {
    place_table_group(P, make_table(rng, "dining_table", 1.1, 0.75, 0.75), 2, 4, false, 40, false);
  }
  if (rng.chance(0.75)) {
    P.try_wall_piece(make_cabinet(rng, "sideboard", rng.uniform(1.2, 1.8), rng.uniform(0.42, 0.5),
                                  rng.uniform(0.8, 0.95)),
                     0.5);
  }
  if (rng.chance(0.5)) {
    P.try_wall_piece(make_cabinet(rng, "china_cabinet", rng.uniform(0.8, 1.2),
                                  rng.uniform(0.4, 0.5), rng.uniform(1.6, 2.0)),
                     0.5);
  }
  if (rng.chance(0.3)) place_sofa_group(P, 0.3, 1.5, 2.2, false);
  storage_pieces(P, rng.uniform_int(0, 2), 0.4);
  extra_chairs(P, rng.uniform_int(1, 3));
}

void furnish_office(Planner& P) {
  Rng& rng = P.rng();
  const int desks =
      std::clamp(static_cast<int>(P.room().area() / 3.5) + rng.uniform_int(-1, 1), 1, 9);
  if (P.room().area() > 20.0 && rng.chance(0.5)) place_desk_island(P);
  for (int i = 0; i < desks; ++i) place_desk_group(P, 0.3);
  if (P.room().area() > 16.0 && rng.chance(0.35)) {
    place_table_group(P, make_round_table(rng, rng.uniform(0.9, 1.1)), 2, 4, false, 20, true);
  }
  if (rng.chance(0.3)) place_sofa_group(P, 0.0, 1.5, 2.1, rng.chance(0.5));
  storage_pieces(P, rng.uniform_int(1, 4), 0.45);
  extra_chairs(P, rng.uniform_int(1, 3));
}

void furnish_kitchen(Planner& P) {
  Rng& rng = P.rng();
  const int runs = rng.chance(0.55) ? 2 : 1;
  for (int r = 0; r < runs; ++r) {
    for (int a = 0; a < 20; ++a) {
      const double len = rng.uniform(1.6, 3.6);
      auto spot = P.random_wall_spot(len, 0.7);
      if (!spot) continue;
      const Model counter = make_counter(rng, len);
      Item c = P.on_wall(counter, spot->first, spot->second, 0.01);
      const int g = -80;
      if (!P.fits(c, g)) continue;
      std::vector<Item> group{c};
      if (rng.chance(0.6)) {
        Item up = P.on_wall(make_upper_cabinet(len), spot->first, spot->second, 0.01, 1.45);
        if (P.fits(up, g, group)) group.push_back(up);
      }
      P.commit(group, P.new_group(), {Planner::front_zone(c, 0.8)});
      break;
    }
  }
  if (rng.chance(0.8)) P.try_wall_piece(make_fridge(rng), 0.7, 30, 0.6, 0.0, 0.04);
  if (P.room().area() > 14.0 && rng.chance(0.4)) {
    // Island with bar stools along its front.
    const int isl = P.try_free(make_counter(rng, rng.uniform(1.2, 2.0)), 0.9);
    if (isl >= 0) {
      const Item is = P.items()[static_cast<std::size_t>(isl)];
      const int stools = rng.uniform_int(0, 3);
      for (int i = 0; i < stools; ++i) {
        const Model st = make_chair(rng);
        const double x =
            (stools == 1 ? 0.0 : -0.5 + i / (stools - 1.0)) * (is.footprint.half.x() * 1.4);
        const Eigen::Vector2d pos =
            is.footprint.c + is.footprint.axis_x() * x +
            is.footprint.axis_y() * (is.footprint.half.y() + 0.1 + 0.5 * st.depth);
        Item c = place(st, pos, is.footprint.yaw + kPi + rng.uniform(-15, 15) * kDeg);
        if (P.fits(c, -91)) P.commit({c}, P.new_group(), {});
      }
    }
  }
  if (rng.chance(0.8)) {
    const bool round = rng.chance(0.4);
    const Model t = round ? make_round_table(rng, rng.uniform(0.8, 1.0))
                          : make_table(rng, "kitchen_table", rng.uniform(0.9, 1.3),
                                       rng.uniform(0.7, 0.85), rng.uniform(0.72, 0.76));
    place_table_group(P, t, 2, 4, false, 30, true);
  }
  storage_pieces(P, rng.uniform_int(0, 2), 0.3);
}

void furnish_lounge(Planner& P) {
  Rng& rng = P.rng();
  const int clusters = rng.uniform_int(1, 3);
  for (int i = 0; i < clusters; ++i)
    place_sofa_group(P, i == 0 ? 0.25 : 0.0, 1.5, 2.6, rng.chance(0.7));
  // Armchairs around a coffee table in the open.
  if (rng.chance(0.6)) {
    const int ct = P.try_free(make_coffee_table(rng), 0.0);
    if (ct >= 0) {
      const Item t = P.items()[static_cast<std::size_t>(ct)];
      for (int side = -1; side <= 1; side += 2) {
        const Model ac =
            rng.chance(0.5) ? make_armchair(rng) : make_sofa(rng, rng.uniform(1.2, 1.6));
        const Eigen::Vector2d pos =
            t.footprint.c +
            t.footprint.axis_y() * side * (t.footprint.half.y() + 0.4 + 0.5 * ac.depth);
        Item c =
            place(ac, pos, yaw_facing(-t.footprint.axis_y() * side) + rng.uniform(-8, 8) * kDeg);
        if (P.fits(c, -90)) P.commit({c}, P.new_group(), {});
      }
    }
  }
  const int tables = rng.uniform_int(1, 2);
  for (int i = 0; i < tables; ++i) {
    place_table_group(P, make_round_table(rng, rng.uniform(0.8, 1.1)), 2, 4, false, 20, false);
  }
  storage_pieces(P, rng.uniform_int(0, 2), 0.4);
  extra_chairs(P, rng.uniform_int(1, 3));
}

void furnish_meeting(Planner& P) {
  Rng& rng = P.rng();
  const Box2 bb = P.room().bounds();
  const double long_side = std::max(bb.width(), bb.depth());
  const double w = std::clamp(rng.uniform(2.0, 3.8), 1.6, long_side - 2.0);
  const double d = rng.uniform(0.9, 1.3);
  const Model table = make_table(rng, "meeting_table", w, d, rng.uniform(0.72, 0.76));
  if (!place_table_group(P, table, 4, 12, rng.chance(0.6), 50, true)) {
    place_table_group(P, make_table(rng, "meeting_table", 1.6, 0.9, 0.74), 3, 6, true, 40, false);
  }
  if (rng.chance(0.2)) {
    P.try_wall_piece(make_tv(rng, false), 0.0, 30, 0.0, rng.uniform(1.0, 1.3), 0.02);
  }
  if (rng.chance(0.2)) place_sofa_group(P, 0.0, 1.5, 2.2, false);
  // Classrooms and big meeting rooms: more tables with chairs.
  const int more = P.room().area() > 25.0 ? rng.uniform_int(0, 3) : 0;
  for (int i = 0; i < more; ++i) {
    place_table_group(P,
                      make_table(rng, "table", rng.uniform(1.2, 1.8), rng.uniform(0.6, 0.8),
                                 rng.uniform(0.72, 0.76)),
                      1, 3, rng.chance(0.5), 15, false);
  }
  storage_pieces(P, rng.uniform_int(1, 3), 0.3);
  extra_chairs(P, rng.uniform_int(0, 4));
}

// Small objects on every surface and on the floor.
void scatter_objects(Planner& P) {
  Rng& rng = P.rng();
  const std::size_t hosts = P.items().size();
  for (std::size_t h = 0; h < hosts; ++h) {
    const std::string kind = P.items()[h].kind;
    const std::size_t ns = P.items()[h].surfaces.size();
    for (std::size_t s = 0; s < ns; ++s) {
      const Surface surf = P.items()[h].surfaces[s];
      const double area = 4.0 * surf.area.half.x() * surf.area.half.y();
      std::string where = "table";
      double density = 2.5;  // objects per m^2
      if (kind == "bookshelf") {
        where = "shelf";
        density = 9.0;
      } else if (kind == "desk") {
        where = "desk";
        density = 4.0;
      } else if (kind == "counter") {
        where = "counter";
        density = 3.5;
      } else if (kind == "nightstand" || kind == "side_table") {
        where = "nightstand";
        density = 6.0;
      } else if (kind == "wardrobe" || kind == "fridge" || kind == "china_cabinet") {
        density = 0.8;
        where = "shelf";
      } else if (kind == "coffee_table" || kind.find("table") != std::string::npos) {
        density = 2.5;
      } else {
        density = 3.0;
      }
      const double mean = 1.5 * density * area;
      const int n =
          std::max(0, static_cast<int>(std::floor(mean * rng.uniform(0.4, 1.6) + rng.uniform())));
      for (int i = 0; i < n; ++i) {
        Model m = make_small_object(rng, where);
        P.try_on_surface(static_cast<int>(h), s, m);
      }
    }
  }
  const int floor_objects = rng.uniform_int(2, 3 + static_cast<int>(P.room().area() / 4.0));
  for (int i = 0; i < floor_objects; ++i) {
    P.try_floor(make_small_object(rng, "floor"), rng.chance(0.75), 10);
  }
}

// Fraction of the room's floor under furniture (items standing on the floor).
double coverage(Planner& P) {
  double a = 0.0;
  for (const auto& it : P.items()) {
    if (it.support < 0 && it.z0 < 0.3) a += 4.0 * it.footprint.half.x() * it.footprint.half.y();
  }
  return a / P.room().area();
}

// Adds pieces that suit the room type until `target` of the floor is covered (ScanNet rooms are
// cluttered: floor and walls are largely hidden behind furniture) or attempts run out.
void fill_room(Planner& P, double target) {
  Rng& rng = P.rng();
  for (int attempt = 0; attempt < 60 && coverage(P) < target; ++attempt) {
    const double r = rng.uniform();
    switch (P.room().type) {
      case RoomType::Office:
      case RoomType::Meeting:
        if (r < 0.35) {
          place_desk_group(P, 0.35);
        } else if (r < 0.6) {
          storage_pieces(P, 1, 0.4);
        } else if (r < 0.8) {
          extra_chairs(P, 1);
        } else {
          place_table_group(P,
                            make_table(rng, "table", rng.uniform(0.8, 1.6), rng.uniform(0.6, 0.9),
                                       rng.uniform(0.7, 0.76)),
                            1, 3, true, 10, false);
        }
        break;
      case RoomType::Bedroom:
        if (r < 0.35) {
          storage_pieces(P, 1, 0.3);
        } else if (r < 0.5) {
          P.try_wall_piece(make_dresser(rng), 0.5);
        } else if (r < 0.7) {
          extra_chairs(P, 1);
        } else if (r < 0.8) {
          P.try_floor(make_side_table(rng), true);
        } else {
          place_desk_group(P, 0.15);
        }
        break;
      default:
        if (r < 0.1) {
          place_sofa_group(P, 0.0, 1.2, 2.0, false);
        } else if (r < 0.4) {
          storage_pieces(P, 1, 0.35);
        } else if (r < 0.65) {
          extra_chairs(P, 1);
        } else if (r < 0.8) {
          P.try_floor(make_side_table(rng), rng.chance(0.5));
        } else {
          place_table_group(P,
                            make_table(rng, "table", rng.uniform(0.8, 1.4), rng.uniform(0.6, 0.9),
                                       rng.uniform(0.7, 0.76)),
                            1, 4, false, 10, false);
        }
        break;
    }
  }
}

}  // namespace

bool items_overlap(const Item& a, const Item& b, double tol) {
  for (const Part& p : a.parts) {
    for (const Part& q : b.parts) {
      const double pz0 = p.centre.z() - p.half.z(), pz1 = p.centre.z() + p.half.z();
      const double qz0 = q.centre.z() - q.half.z(), qz1 = q.centre.z() + q.half.z();
      if (!(pz0 < qz1 - tol && qz0 < pz1 - tol)) continue;
      if (overlaps(part_rect(p), part_rect(q), tol)) return true;
    }
  }
  return false;
}

std::vector<Item> furnish(const Room& room, Rng& rng) {
  Planner P(room, rng);
  switch (room.type) {
    case RoomType::Bedroom:
      furnish_bedroom(P);
      break;
    case RoomType::Living:
      furnish_living(P);
      break;
    case RoomType::Dining:
      furnish_dining(P);
      break;
    case RoomType::Office:
      furnish_office(P);
      break;
    case RoomType::Kitchen:
      furnish_kitchen(P);
      break;
    case RoomType::Meeting:
      furnish_meeting(P);
      break;
    case RoomType::Lounge:
      furnish_lounge(P);
      break;
  }
  fill_room(P, rng.uniform(0.4, 0.55));
  if (rng.chance(0.5)) P.try_floor(make_plant(rng, true), true);
  scatter_objects(P);
  return std::move(P.items());
}

}  // namespace occwm::synth
