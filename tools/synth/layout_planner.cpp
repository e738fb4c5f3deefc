#include "layout_planner.h"

#include <cmath>

namespace occwm::synth::layout {

ORect part_rect(const Part& p) {
  if (p.shape == Part::Shape::Cylinder)
    return ORect{{p.centre.x(), p.centre.y()}, {p.half.x(), p.half.x()}, 0.0};
  return ORect{{p.centre.x(), p.centre.y()}, {p.half.x(), p.half.y()}, p.yaw};
}

Planner::Planner(const Room& room, Rng& rng) : room_(room), rng_(rng) {
  for (const auto& d : room.doors) {
    zones_.push_back({wall_rect(d.wall, d.t0 - 0.15, d.t1 + 0.15, 0.0, 1.0), -1.0, 1e9, -2});
  }
  for (const auto& w : room.windows) {
    zones_.push_back(
        {wall_rect(w.wall, w.t0 - 0.05, w.t1 + 0.05, 0.0, 0.7), w.z0 - 0.02, w.z1, -2});
  }
}

ORect Planner::wall_rect(int wi, double s0, double s1, double n0, double n1) const {
  const WallSegment& w = wall(wi);
  const Eigen::Vector2d c = w.at(0.5 * (s0 + s1)) + w.inward * (0.5 * (n0 + n1));
  return ORect{c, {0.5 * (s1 - s0), 0.5 * (n1 - n0)}, yaw_facing(w.inward)};
}

Item Planner::on_wall(const Model& m, int wi, double s, double gap, double z) const {
  const WallSegment& w = wall(wi);
  return place(m, w.at(s) + w.inward * (gap + 0.5 * m.depth), yaw_facing(w.inward), z);
}

bool Planner::fits(const Item& it, int group, const std::vector<Item>& pending) const {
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

void Planner::commit(std::vector<Item> group_items, int group, const std::vector<ORect>& fronts) {
  for (auto& it : group_items) {
    it.group = group;
    items_.push_back(std::move(it));
  }
  for (const auto& f : fronts) zones_.push_back({f, -1.0, 1e9, group});
}

ORect Planner::front_zone(const Item& it, double depth) {
  const ORect& f = it.footprint;
  return ORect{f.c + f.axis_y() * (f.half.y() + 0.5 * depth), {f.half.x(), 0.5 * depth}, f.yaw};
}

std::optional<std::pair<int, double>> Planner::random_wall_spot(double w, double corner) {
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

int Planner::try_wall_piece(const Model& m, double front_clear, int attempts, double corner,
                            double z, double gap) {
  for (int a = 0; a < attempts; ++a) {
    auto spot = random_wall_spot(m.width, corner);
    if (!spot) return -1;
    Item it = on_wall(m, spot->first, spot->second, gap, z);
    if (const int index = commit_single(it, front_clear); index >= 0) return index;
  }
  return -1;
}

int Planner::commit_single(const Item& it, double front_clear) {
  if (!fits(it, next_group_)) return -1;
  std::vector<ORect> fronts;
  if (front_clear > 0) fronts.push_back(front_zone(it, front_clear));
  commit({it}, new_group(), fronts);
  return static_cast<int>(items_.size()) - 1;
}

bool Planner::try_on_surface(int host, std::size_t surface_index, const Model& m, int attempts) {
  const Surface s = items_[static_cast<std::size_t>(host)].surfaces[surface_index];
  if (m.height > s.free_height) return false;
  for (int a = 0; a < attempts; ++a) {
    const double turn = rng_.uniform_int(0, 3) * 0.5 * kPi + rng_.uniform(-15, 15) * kDeg;
    const ORect probe{{0, 0}, {0.5 * m.width, 0.5 * m.depth}, turn};
    const Box2 b = probe.bounds();
    const double mx = s.area.half.x() + b.x0, my = s.area.half.y() + b.y0;
    if (mx < 0 || my < 0) return false;
    const double ly = rng_.uniform(-my, my), lx = rng_.uniform(-mx, mx);
    const Eigen::Vector2d local(lx, ly);
    const Eigen::Vector2d c = s.area.c + rotate2(local, s.area.yaw);
    if (add_supported(place(m, c, s.area.yaw + turn, s.z), host)) return true;
  }
  return false;
}

bool Planner::try_floor(const Model& m, bool near_wall, int attempts) {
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
      const double cy = rng_.uniform(bb.y0, bb.y1), cx = rng_.uniform(bb.x0, bb.x1);
      const Eigen::Vector2d c(cx, cy);
      it = place(m, c, rng_.uniform(0, 2 * kPi));
    }
    const int g = next_group_;
    if (!fits(it, g)) continue;
    commit({it}, new_group(), {});
    return true;
  }
  return false;
}

int Planner::try_free(const Model& m, double front_clear, int attempts) {
  const Box2 bb = room_.bounds();
  for (int a = 0; a < attempts; ++a) {
    const double cy = rng_.uniform(bb.y0, bb.y1), cx = rng_.uniform(bb.x0, bb.x1);
    const Eigen::Vector2d c(cx, cy);
    const double yaw = rng_.uniform_int(0, 3) * 0.5 * kPi + rng_.uniform(-5, 5) * kDeg;
    Item it = place(m, c, yaw);
    if (const int index = commit_single(it, front_clear); index >= 0) return index;
  }
  return -1;
}

bool Planner::add_supported(Item it, int host) {
  for (std::size_t i = 0; i < items_.size(); ++i) {
    if (static_cast<int>(i) == host) continue;
    if (collide(it, items_[i], 0.01)) return false;
  }
  it.support = host;
  if (host >= 0) it.group = items_[static_cast<std::size_t>(host)].group;
  items_.push_back(std::move(it));
  return true;
}

bool Planner::collide(const Item& a, const Item& b, double clearance) {
  if (!(a.z0 < b.z1 - 1e-6 && b.z0 < a.z1 - 1e-6)) return false;
  return overlaps(a.footprint.expanded(clearance), b.footprint);
}

}  // namespace occwm::synth::layout
