#include "layout_groups.h"

#include <algorithm>
#include <cmath>

namespace occwm::synth::layout {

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
    const double cy = rng.uniform(bb.y0, bb.y1), cx = rng.uniform(bb.x0, bb.x1);
    const Eigen::Vector2d c(cx, cy);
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
      const double h = rng.uniform(0.7, 1.1), d = rng.uniform(0.4, 0.6), w = rng.uniform(0.6, 1.8);
      P.try_wall_piece(make_cabinet(rng, "cabinet", w, d, h), 0.5, 30, 0.4);
    } else if (r < shelf_p + 0.65 * (1 - shelf_p)) {
      const double h = rng.uniform(1.6, 2.1), d = rng.uniform(0.4, 0.6), w = rng.uniform(0.6, 1.2);
      P.try_wall_piece(make_cabinet(rng, "tall_cabinet", w, d, h), 0.5, 30, 0.5);
    } else {
      const double h = rng.uniform(0.45, 0.8), d = rng.uniform(0.35, 0.5),
                   w = rng.uniform(0.8, 2.0);
      P.try_wall_piece(make_cabinet(rng, "low_cabinet", w, d, h), 0.5, 30, 0.3);
    }
  }
}

void extra_chairs(Planner& P, int n) {
  Rng& rng = P.rng();
  for (int i = 0; i < n; ++i) {
    const double r = rng.uniform();
    const bool near_wall = rng.chance(0.6);
    P.try_floor(r < 0.5 ? make_chair(rng) : (r < 0.8 ? make_office_chair(rng) : make_armchair(rng)),
                near_wall, 12);
  }
}

}  // namespace occwm::synth::layout
