#include "layout_rooms.h"

#include <algorithm>
#include <cmath>

#include "layout_groups.h"

namespace occwm::synth::layout {
namespace {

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
    const double h = rng.uniform(0.72, 0.77), d = rng.uniform(0.75, 0.95),
                 w = rng.uniform(1.0, 1.6);
    place_table_group(P, make_table(rng, "dining_table", w, d, h), 2, 4, false, 20, false);
  }
  storage_pieces(P, rng.uniform_int(1, 4), 0.4);
  extra_chairs(P, rng.uniform_int(1, 3));
  if (rng.chance(0.4)) P.try_floor(make_floor_lamp(rng), true);
}

void furnish_dining(Planner& P) {
  Rng& rng = P.rng();
  const bool round = rng.chance(0.25);
  const auto rect_table = [&rng] {
    const double h = rng.uniform(0.72, 0.77), d = rng.uniform(0.8, 1.0), w = rng.uniform(1.2, 1.9);
    return make_table(rng, "dining_table", w, d, h);
  };
  const Model table = round ? make_round_table(rng, rng.uniform(0.9, 1.25)) : rect_table();
  if (!place_table_group(P, table, 3, 6, false, 40, true)) {
    place_table_group(P, make_table(rng, "dining_table", 1.1, 0.75, 0.75), 2, 4, false, 40, false);
  }
  if (rng.chance(0.75)) {
    const double h = rng.uniform(0.8, 0.95), d = rng.uniform(0.42, 0.5), w = rng.uniform(1.2, 1.8);
    P.try_wall_piece(make_cabinet(rng, "sideboard", w, d, h), 0.5);
  }
  if (rng.chance(0.5)) {
    const double h = rng.uniform(1.6, 2.0), d = rng.uniform(0.4, 0.5), w = rng.uniform(0.8, 1.2);
    P.try_wall_piece(make_cabinet(rng, "china_cabinet", w, d, h), 0.5);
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
    const auto rect_table = [&rng] {
      const double h = rng.uniform(0.72, 0.76), d = rng.uniform(0.7, 0.85),
                   w = rng.uniform(0.9, 1.3);
      return make_table(rng, "kitchen_table", w, d, h);
    };
    const Model t = round ? make_round_table(rng, rng.uniform(0.8, 1.0)) : rect_table();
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
    const double height = rng.uniform(1.0, 1.3);
    P.try_wall_piece(make_tv(rng, false), 0.0, 30, 0.0, height, 0.02);
  }
  if (rng.chance(0.2)) place_sofa_group(P, 0.0, 1.5, 2.2, false);
  // Classrooms and big meeting rooms: more tables with chairs.
  const int more = P.room().area() > 25.0 ? rng.uniform_int(0, 3) : 0;
  for (int i = 0; i < more; ++i) {
    const bool facing = rng.chance(0.5);
    const double th = rng.uniform(0.72, 0.76), td = rng.uniform(0.6, 0.8), tw = rng.uniform(1.2, 1.8);
    place_table_group(P, make_table(rng, "table", tw, td, th), 1, 3, facing, 15, false);
  }
  storage_pieces(P, rng.uniform_int(1, 3), 0.3);
  extra_chairs(P, rng.uniform_int(0, 4));
}

// Fraction of the room's floor under furniture (items standing on the floor).
double coverage(Planner& P) {
  double a = 0.0;
  for (const auto& it : P.items()) {
    if (it.support < 0 && it.z0 < 0.3) a += 4.0 * it.footprint.half.x() * it.footprint.half.y();
  }
  return a / P.room().area();
}

}  // namespace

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
          const double h = rng.uniform(0.7, 0.76), d = rng.uniform(0.6, 0.9),
                       w = rng.uniform(0.8, 1.6);
          place_table_group(P, make_table(rng, "table", w, d, h), 1, 3, true, 10, false);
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
          const bool near_wall = rng.chance(0.5);
          P.try_floor(make_side_table(rng), near_wall);
        } else {
          const double h = rng.uniform(0.7, 0.76), d = rng.uniform(0.6, 0.9),
                       w = rng.uniform(0.8, 1.4);
          place_table_group(P, make_table(rng, "table", w, d, h), 1, 4, false, 10, false);
        }
        break;
    }
  }
}

void furnish_room_type(Planner& P) {
  switch (P.room().type) {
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
}

}  // namespace occwm::synth::layout
