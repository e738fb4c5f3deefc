#include "occwm/synth/furniture.h"

#include <array>

#include "occwm/classes.h"

#include <algorithm>
#include <cmath>

namespace occwm::synth {
namespace {

const std::uint8_t kChair = to_u8(Label::Chair), kBed = to_u8(Label::Bed),
                   kSofa = to_u8(Label::Sofa), kTable = to_u8(Label::Table),
                   kTvs = to_u8(Label::Tvs), kFurn = to_u8(Label::Furniture),
                   kObj = to_u8(Label::Objects);

Model start(const std::string& kind, std::uint8_t label, double w, double d, double h) {
  Model m;
  m.kind = kind;
  m.label = label;
  m.width = w;
  m.depth = d;
  m.height = h;
  return m;
}

// A box given by its centre in x/y, its bottom z and its full sizes.
void box(Model& m, double cx, double cy, double z0, double sx, double sy, double sz,
         std::uint8_t label) {
  Part p;
  p.shape = Part::Shape::Box;
  p.centre = {cx, cy, z0 + 0.5 * sz};
  p.half = {0.5 * sx, 0.5 * sy, 0.5 * sz};
  p.label = label;
  m.parts.push_back(p);
}

void cylinder(Model& m, double cx, double cy, double z0, double r, double h, std::uint8_t label) {
  Part p;
  p.shape = Part::Shape::Cylinder;
  p.centre = {cx, cy, z0 + 0.5 * h};
  p.half = {r, r, 0.5 * h};
  p.label = label;
  m.parts.push_back(p);
}

void surface(Model& m, double cx, double cy, double sx, double sy, double z, double free_h) {
  Surface s;
  s.area = ORect{{cx, cy}, {0.5 * sx, 0.5 * sy}, 0.0};
  s.z = z;
  s.free_height = free_h;
  m.surfaces.push_back(s);
}

// Four legs of size `leg` inset by `inset` from the corners of a w x d footprint.
void legs(Model& m, double w, double d, double h, double leg, double inset, std::uint8_t label) {
  const double x = 0.5 * w - inset - 0.5 * leg, y = 0.5 * d - inset - 0.5 * leg;
  for (int sx = -1; sx <= 1; sx += 2)
    for (int sy = -1; sy <= 1; sy += 2) box(m, sx * x, sy * y, 0.0, leg, leg, h, label);
}

}  // namespace

Item place(const Model& m, const Eigen::Vector2d& centre, double yaw, double z_base) {
  Item it;
  it.kind = m.kind;
  it.label = m.label;
  it.footprint = ORect{centre, {0.5 * m.width, 0.5 * m.depth}, yaw};
  it.z0 = z_base;
  it.z1 = z_base + m.height;
  for (const Part& p : m.parts) {
    Part q = p;
    const Eigen::Vector2d c = centre + rotate2({p.centre.x(), p.centre.y()}, yaw);
    q.centre = {c.x(), c.y(), p.centre.z() + z_base};
    q.yaw = p.yaw + yaw;
    it.parts.push_back(q);
  }
  for (const Surface& s : m.surfaces) {
    Surface t = s;
    t.area.c = centre + rotate2(s.area.c, yaw);
    t.area.yaw = s.area.yaw + yaw;
    t.z = s.z + z_base;
    it.surfaces.push_back(t);
  }
  return it;
}

double yaw_facing(const Eigen::Vector2d& front) {
  // rotate2((0, 1), yaw) = (-sin yaw, cos yaw) = front.
  return std::atan2(-front.x(), front.y());
}

Model make_chair(Rng& rng) {
  const double w = rng.uniform(0.42, 0.5), d = rng.uniform(0.46, 0.54);
  const double seat = rng.uniform(0.43, 0.48), top = rng.uniform(0.82, 0.95);
  Model m = start("chair", kChair, w, d, top);
  legs(m, w, d, seat - 0.04, 0.04, 0.01, kChair);
  box(m, 0, 0, seat - 0.04, w, d, 0.05, kChair);
  box(m, 0, -0.5 * d + 0.025, seat, w, 0.05, top - seat, kChair);
  return m;
}

Model make_office_chair(Rng& rng) {
  const double w = rng.uniform(0.58, 0.66);
  const double seat = rng.uniform(0.45, 0.52), top = rng.uniform(0.9, 1.1);
  Model m = start("office_chair", kChair, w, w, top);
  cylinder(m, 0, 0, 0.0, 0.5 * w - 0.01, 0.1, kChair);    // star base and casters
  cylinder(m, 0, 0, 0.1, 0.035, seat - 0.16, kChair);     // gas column
  box(m, 0, 0.02, seat - 0.08, 0.5, 0.48, 0.08, kChair);  // seat
  box(m, 0, -0.5 * w + 0.06, seat + 0.05, 0.46, 0.07, top - seat - 0.05, kChair);  // back
  if (rng.chance(0.6)) {
    for (int s = -1; s <= 1; s += 2) box(m, s * 0.26, 0.02, seat + 0.12, 0.05, 0.3, 0.05, kChair);
  }
  return m;
}

Model make_armchair(Rng& rng) {
  const double w = rng.uniform(0.8, 0.95), d = rng.uniform(0.78, 0.9);
  const double top = rng.uniform(0.78, 0.95), arm_w = rng.uniform(0.12, 0.2);
  const double arm_h = rng.uniform(0.55, 0.65), seat = rng.uniform(0.4, 0.46);
  Model m = start("armchair", kChair, w, d, top);
  box(m, 0, 0, 0.06, w, d, seat - 0.06, kChair);
  box(m, 0, -0.5 * d + 0.1, seat, w, 0.2, top - seat, kChair);
  for (int s = -1; s <= 1; s += 2) {
    box(m, s * (0.5 * w - 0.5 * arm_w), 0.05, seat, arm_w, d - 0.1, arm_h - seat, kChair);
  }
  legs(m, w, d, 0.06, 0.05, 0.03, kChair);
  return m;
}

Model make_sofa(Rng& rng, double width) {
  const double d = rng.uniform(0.85, 0.98), top = rng.uniform(0.78, 0.92);
  const double seat = rng.uniform(0.4, 0.46), arm_w = rng.uniform(0.15, 0.24);
  const double arm_h = rng.uniform(0.55, 0.66), back_d = rng.uniform(0.18, 0.26);
  Model m = start("sofa", kSofa, width, d, top);
  legs(m, width, d, 0.08, 0.05, 0.04, kSofa);
  box(m, 0, 0, 0.08, width, d, seat - 0.08, kSofa);
  box(m, 0, -0.5 * d + 0.5 * back_d, seat, width, back_d, top - seat, kSofa);
  for (int s = -1; s <= 1; s += 2) {
    box(m, s * (0.5 * width - 0.5 * arm_w), 0.0, seat, arm_w, d, arm_h - seat, kSofa);
  }
  // Throw pillows (objects) leaning on the back.
  const int pillows = rng.uniform_int(0, 3);
  const double span = width - 2 * arm_w - 0.5;
  for (int i = 0; i < pillows && span > 0; ++i) {
    const double x = -0.5 * span + span * (pillows == 1 ? 0.5 : i / (pillows - 1.0));
    box(m, x, -0.5 * d + back_d + 0.07, seat, 0.42, 0.14, 0.38, kObj);
  }
  return m;
}

Model make_bed(Rng& rng, bool double_bed) {
  const double w = double_bed ? rng.uniform(1.4, 1.85) : rng.uniform(0.9, 1.05);
  const double len = rng.uniform(1.98, 2.18);
  const double frame_h = rng.uniform(0.25, 0.35), mattress = rng.uniform(0.2, 0.28);
  const double head_h = rng.uniform(0.9, 1.25);
  Model m = start("bed", kBed, w, len, head_h);
  box(m, 0, 0.04, 0.0, w, len - 0.08, frame_h, kBed);              // frame
  box(m, 0, 0.05, frame_h, w - 0.04, len - 0.14, mattress, kBed);  // mattress
  box(m, 0, -0.5 * len + 0.04, 0.0, w, 0.08, head_h, kBed);        // headboard
  const double top = frame_h + mattress;
  if (rng.chance(0.6)) {  // duvet over the lower two thirds, hanging over the sides
    box(m, 0, 0.05 + 0.12 * len, top, w - 0.02, 0.7 * len, 0.05, kBed);
  }
  if (rng.chance(0.3)) box(m, 0, 0.5 * len - 0.04, 0.0, w, 0.08, top + 0.15, kBed);  // footboard
  const int pillows = double_bed ? rng.uniform_int(1, 3) : rng.uniform_int(0, 1);
  for (int i = 0; i < pillows; ++i) {
    const double pw = pillows == 1 ? std::min(0.6, w - 0.2) : std::min(0.6, w / pillows - 0.1);
    const double x = pillows == 1 ? 0.0 : -0.5 * w + (i + 0.5) * w / pillows;
    box(m, x, -0.5 * len + 0.32, top, pw, 0.38, 0.13, kObj);
  }
  return m;
}

Model make_table(Rng& rng, const std::string& kind, double width, double depth, double height) {
  Model m = start(kind, kTable, width, depth, height);
  const double thick = rng.uniform(0.03, 0.05), leg = rng.uniform(0.05, 0.08);
  box(m, 0, 0, height - thick, width, depth, thick, kTable);
  legs(m, width, depth, height - thick, leg, rng.uniform(0.03, 0.1), kTable);
  if (width > 2.2) {  // long tables get a middle pair of legs
    for (int s = -1; s <= 1; s += 2) {
      box(m, 0, s * (0.5 * depth - 0.08), 0, leg, leg, height - thick, kTable);
    }
  }
  surface(m, 0, 0, width - 0.08, depth - 0.08, height, 0.6);
  return m;
}

Model make_round_table(Rng& rng, double diameter) {
  const double h = rng.uniform(0.72, 0.77);
  Model m = start("round_table", kTable, diameter, diameter, h);
  cylinder(m, 0, 0, h - 0.04, 0.5 * diameter, 0.04, kTable);
  cylinder(m, 0, 0, 0.03, 0.06, h - 0.07, kTable);
  cylinder(m, 0, 0, 0.0, 0.26, 0.03, kTable);
  // The largest square inside the top holds the objects.
  surface(m, 0, 0, 0.68 * diameter, 0.68 * diameter, h, 0.6);
  return m;
}

Model make_coffee_table(Rng& rng) {
  const double w = rng.uniform(0.9, 1.3), d = rng.uniform(0.5, 0.72), h = rng.uniform(0.38, 0.46);
  Model m = make_table(rng, "coffee_table", w, d, h);
  if (rng.chance(0.4)) box(m, 0, 0, 0.1, w - 0.12, d - 0.12, 0.03, kTable);  // lower shelf
  return m;
}

Model make_side_table(Rng& rng) {
  const double s = rng.uniform(0.4, 0.56);
  return make_table(rng, "side_table", s, s, rng.uniform(0.5, 0.62));
}

Model make_desk(Rng& rng) {
  const double w = rng.uniform(1.2, 1.6), d = rng.uniform(0.6, 0.8), h = rng.uniform(0.72, 0.76);
  Model m = start("desk", kTable, w, d, h);
  box(m, 0, 0, h - 0.03, w, d, 0.03, kTable);
  if (rng.chance(0.5)) {  // panel ends
    for (int s = -1; s <= 1; s += 2) box(m, s * (0.5 * w - 0.015), 0, 0, 0.03, d, h - 0.03, kTable);
    box(m, 0, -0.5 * d + 0.05, 0.35, w - 0.06, 0.02, h - 0.38, kTable);  // modesty panel
  } else {
    legs(m, w, d, h - 0.03, 0.05, 0.03, kTable);
  }
  if (rng.chance(0.35)) {  // drawer pedestal under one end
    const double side = rng.chance(0.5) ? 1.0 : -1.0;
    box(m, side * (0.5 * w - 0.25), -0.05, 0.0, 0.4, d - 0.2, h - 0.05, kFurn);
  }
  surface(m, 0, 0, w - 0.06, d - 0.06, h, 0.6);
  return m;
}

Model make_tv(Rng& rng, bool with_foot) {
  const double w = rng.uniform(0.9, 1.45), h = 0.58 * w, d = rng.uniform(0.05, 0.09);
  const double lift = with_foot ? 0.1 : 0.0;
  Model m = start("tv", kTvs, w, with_foot ? 0.26 : d, h + lift);
  box(m, 0, 0, lift, w, d, h, kTvs);
  if (with_foot) {
    box(m, 0, 0, 0.0, 0.08, 0.06, lift, kTvs);
    box(m, 0, 0, 0.0, 0.45, 0.24, 0.03, kTvs);
  }
  return m;
}

Model make_monitor(Rng& rng) {
  const double w = rng.uniform(0.48, 0.62), h = rng.uniform(0.3, 0.38);
  Model m = start("monitor", kTvs, w, 0.2, h + 0.12);
  box(m, 0, -0.02, 0.12, w, 0.04, h, kTvs);
  box(m, 0, -0.04, 0.0, 0.06, 0.04, 0.12, kTvs);
  box(m, 0, -0.02, 0.0, 0.22, 0.18, 0.02, kTvs);
  return m;
}

Model make_cabinet(Rng& /*rng*/, const std::string& kind, double width, double depth,
                   double height) {
  Model m = start(kind, kFurn, width, depth, height);
  box(m, 0, 0, 0.0, width, depth, height, kFurn);
  surface(m, 0, 0, width - 0.06, depth - 0.06, height, 0.45);
  return m;
}

Model make_wardrobe(Rng& rng) {
  const double h = rng.uniform(1.9, 2.2), d = rng.uniform(0.55, 0.65), w = rng.uniform(0.9, 2.0);
  Model m = make_cabinet(rng, "wardrobe", w, d, h);
  m.surfaces.front().free_height = 0.3;
  return m;
}

Model make_dresser(Rng& rng) {
  const double h = rng.uniform(0.75, 1.0), d = rng.uniform(0.45, 0.55), w = rng.uniform(0.9, 1.4);
  return make_cabinet(rng, "dresser", w, d, h);
}

Model make_nightstand(Rng& rng) {
  const double h = rng.uniform(0.45, 0.6), d = rng.uniform(0.36, 0.45), w = rng.uniform(0.4, 0.52);
  return make_cabinet(rng, "nightstand", w, d, h);
}

Model make_bookshelf(Rng& rng, double max_width) {
  const double w = std::min(max_width, rng.uniform(0.7, 1.2)), d = rng.uniform(0.28, 0.38);
  const double h = rng.uniform(1.1, 2.0);
  Model m = start("bookshelf", kFurn, w, d, h);
  const double t = 0.02;
  for (int s = -1; s <= 1; s += 2) box(m, s * (0.5 * w - 0.5 * t), 0, 0, t, d, h, kFurn);
  box(m, 0, -0.5 * d + 0.5 * t, 0, w, t, h, kFurn);  // back
  box(m, 0, 0, 0.0, w, d, 0.08, kFurn);              // plinth
  box(m, 0, 0, h - t, w, d, t, kFurn);               // top
  const double pitch = rng.uniform(0.32, 0.4);
  for (double z = 0.08; z < h - 0.2; z += pitch) {
    if (z > 0.08) box(m, 0, 0, z - t, w, d, t, kFurn);
    surface(m, 0, 0.01, w - 2 * t - 0.02, d - t - 0.04, z, std::min(pitch, h - t - z) - 0.03);
  }
  surface(m, 0, 0, w - 0.04, d - 0.04, h, 0.35);
  return m;
}

Model make_tv_stand(Rng& rng) {
  const double h = rng.uniform(0.45, 0.6), d = rng.uniform(0.4, 0.5), w = rng.uniform(1.2, 1.8);
  return make_cabinet(rng, "tv_stand", w, d, h);
}

Model make_counter(Rng& rng, double length) {
  const double d = rng.uniform(0.58, 0.65), h = rng.uniform(0.88, 0.92);
  Model m = start("counter", kFurn, length, d, h);
  box(m, 0, -0.03, 0.0, length, d - 0.06, h - 0.04, kFurn);  // base cabinets, recessed doors
  box(m, 0, 0, h - 0.04, length, d, 0.04, kFurn);            // worktop
  surface(m, 0, 0, length - 0.06, d - 0.08, h, 0.45);
  return m;
}

Model make_upper_cabinet(double length) {
  Model m = start("upper_cabinet", kFurn, length, 0.35, 0.7);
  box(m, 0, 0, 0.0, length, 0.35, 0.7, kFurn);
  return m;
}

Model make_fridge(Rng& rng) {
  const double h = rng.uniform(1.7, 1.9), d = rng.uniform(0.65, 0.75), w = rng.uniform(0.6, 0.8);
  return make_cabinet(rng, "fridge", w, d, h);
}

Model make_plant(Rng& rng, bool on_floor) {
  const double pot_r = on_floor ? rng.uniform(0.12, 0.2) : rng.uniform(0.06, 0.1);
  const double pot_h = on_floor ? rng.uniform(0.25, 0.4) : rng.uniform(0.08, 0.14);
  const double leaf_r = on_floor ? rng.uniform(0.22, 0.36) : rng.uniform(0.08, 0.15);
  const double leaf_h = on_floor ? rng.uniform(0.4, 0.9) : rng.uniform(0.1, 0.25);
  Model m = start("plant", kObj, 2 * leaf_r, 2 * leaf_r, pot_h + leaf_h);
  cylinder(m, 0, 0, 0.0, pot_r, pot_h, kObj);
  cylinder(m, 0, 0, pot_h, leaf_r, leaf_h, kObj);
  return m;
}

Model make_floor_lamp(Rng& rng) {
  const double h = rng.uniform(1.3, 1.7), shade_r = rng.uniform(0.16, 0.24);
  Model m = start("floor_lamp", kObj, 2 * shade_r, 2 * shade_r, h);
  cylinder(m, 0, 0, 0.0, 0.14, 0.03, kObj);
  cylinder(m, 0, 0, 0.03, 0.015, h - 0.33, kObj);
  cylinder(m, 0, 0, h - 0.3, shade_r, 0.3, kObj);
  return m;
}

Model make_small_object(Rng& rng, const std::string& where) {
  // Kinds: 0 box, 1 books, 2 bottle, 3 cup, 4 bowl, 5 lamp, 6 plant, 7 laptop, 8 keyboard,
  // 9 bin, 10 bag, 11 big box.
  std::array<double, 12> w{};
  if (where == "floor") {
    w = {0, 0, 0, 0, 0, 0, 1.0, 0, 0, 1.4, 0.8, 1.2};
  } else if (where == "shelf") {
    w = {0.8, 3.0, 0.4, 0, 0.3, 0, 0.3, 0, 0, 0, 0, 0.3};
  } else if (where == "desk") {
    w = {0.6, 1.0, 0.6, 0.6, 0, 0.4, 0.2, 0.9, 0.9, 0, 0, 0};
  } else if (where == "counter") {
    w = {1.0, 0.2, 1.4, 0.8, 0.8, 0, 0.3, 0, 0, 0, 0, 0.6};
  } else if (where == "nightstand") {
    w = {0.3, 0.6, 0.4, 0.3, 0, 2.0, 0.2, 0, 0, 0, 0, 0};
  } else {  // table
    w = {0.7, 0.8, 1.0, 0.8, 0.9, 0.3, 0.5, 0.3, 0, 0, 0.2, 0};
  }
  switch (rng.weighted(w)) {
    case 0: {
      const double sx = rng.uniform(0.1, 0.35), sy = rng.uniform(0.1, 0.3);
      const double h = rng.uniform(0.06, 0.3);
      Model m = start("box", kObj, sx, sy, h);
      box(m, 0, 0, 0, sx, sy, h, kObj);
      return m;
    }
    case 1: {
      const bool standing = where == "shelf" && rng.chance(0.7);
      const double sx = standing ? rng.uniform(0.15, 0.6) : rng.uniform(0.15, 0.25);
      const double sy = standing ? rng.uniform(0.15, 0.24) : rng.uniform(0.2, 0.3);
      const double h = standing ? rng.uniform(0.18, 0.28) : rng.uniform(0.03, 0.16);
      Model m = start("books", kObj, sx, sy, h);
      box(m, 0, 0, 0, sx, sy, h, kObj);
      return m;
    }
    case 2: {
      const double r = rng.uniform(0.03, 0.045), h = rng.uniform(0.18, 0.32);
      Model m = start("bottle", kObj, 2 * r, 2 * r, h);
      cylinder(m, 0, 0, 0, r, h, kObj);
      return m;
    }
    case 3: {
      Model m = start("cup", kObj, 0.09, 0.09, 0.1);
      cylinder(m, 0, 0, 0, 0.045, 0.1, kObj);
      return m;
    }
    case 4: {
      const double r = rng.uniform(0.08, 0.14);
      Model m = start("bowl", kObj, 2 * r, 2 * r, 0.06);
      cylinder(m, 0, 0, 0, r, 0.06, kObj);
      return m;
    }
    case 5: {
      const double shade = rng.uniform(0.1, 0.17), h = rng.uniform(0.35, 0.55);
      Model m = start("lamp", kObj, 2 * shade, 2 * shade, h);
      cylinder(m, 0, 0, 0, 0.08, 0.03, kObj);
      cylinder(m, 0, 0, 0.03, 0.015, h - 0.23, kObj);
      cylinder(m, 0, 0, h - 0.2, shade, 0.2, kObj);
      return m;
    }
    case 6:
      return make_plant(rng, where == "floor");
    case 7: {
      Model m = start("laptop", kObj, 0.34, 0.26, 0.23);
      box(m, 0, 0.01, 0, 0.34, 0.24, 0.02, kObj);
      box(m, 0, -0.12, 0, 0.34, 0.02, 0.23, kObj);
      return m;
    }
    case 8: {
      Model m = start("keyboard", kObj, 0.44, 0.15, 0.03);
      box(m, 0, 0, 0, 0.44, 0.15, 0.03, kObj);
      return m;
    }
    case 9: {
      const double r = rng.uniform(0.12, 0.19), h = rng.uniform(0.28, 0.42);
      Model m = start("bin", kObj, 2 * r, 2 * r, h);
      cylinder(m, 0, 0, 0, r, h, kObj);
      return m;
    }
    case 10: {
      const double sx = rng.uniform(0.28, 0.4), sy = rng.uniform(0.16, 0.26);
      const double h = rng.uniform(0.3, 0.45);
      Model m = start("bag", kObj, sx, sy, h);
      box(m, 0, 0, 0, sx, sy, h, kObj);
      return m;
    }
    default: {
      const double sx = rng.uniform(0.3, 0.6), sy = rng.uniform(0.3, 0.5);
      const double h = rng.uniform(0.2, 0.5);
      Model m = start("big_box", kObj, sx, sy, h);
      box(m, 0, 0, 0, sx, sy, h, kObj);
      return m;
    }
  }
}

}  // namespace occwm::synth
