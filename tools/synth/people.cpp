// People walking in the room (people.h).
#include "occwm/synth/people.h"

#include <algorithm>
#include <cmath>

#include "occwm/classes.h"
#include "occwm/synth/raster.h"
#include "occwm/synth/trajectory.h"

namespace occwm::synth {
namespace {

// A point just inside the room in front of a door, and one in the annex beyond it; false when
// the room side is not walkable.
bool door_points(const Room& room, const Opening& d, const FreeSpace& fs, Eigen::Vector2d& in,
                 Eigen::Vector2d& out) {
  const WallSegment& w = room.walls[static_cast<std::size_t>(d.wall)];
  const Eigen::Vector2d mid = w.at(0.5 * (d.t0 + d.t1));
  for (double depth = 0.35; depth <= 1.0; depth += 0.08) {
    in = mid + w.inward * depth;
    if (fs.free(in)) {
      out = mid - w.inward * (room.wall_thickness + 0.45);
      return true;
    }
  }
  return false;
}

Eigen::Vector2d random_free(const FreeSpace& fs, Rng& rng) {
  const auto& cells = fs.cells();
  const int i = rng.uniform_int(0, static_cast<int>(cells.size()) - 1);
  return fs.centre(cells[static_cast<std::size_t>(i)]);
}

}  // namespace

PersonPose Person::at(double t) const {
  PersonPose p;
  if (times.empty()) return p;
  if ((enters && t < times.front()) || (leaves && t > times.back())) return p;
  p.present = true;
  if (t <= times.front() || times.size() == 1) {
    p.position = points.front();
    if (points.size() > 1) {
      const Eigen::Vector2d d = points[1] - points[0];
      p.heading = std::atan2(d.y(), d.x());
    }
    return p;
  }
  std::size_t i = 1;
  while (i + 1 < times.size() && times[i] < t) ++i;
  const double t0 = times[i - 1], t1 = times[i];
  const double a = t1 > t0 ? std::clamp((t - t0) / (t1 - t0), 0.0, 1.0) : 1.0;
  p.position = points[i - 1] + (points[i] - points[i - 1]) * a;
  // The heading of the last leg that moved (kept while pausing).
  for (std::size_t j = i; j >= 1; --j) {
    const Eigen::Vector2d d = points[j] - points[j - 1];
    if (d.norm() > 1e-6) {
      p.heading = std::atan2(d.y(), d.x());
      break;
    }
  }
  return p;
}

std::vector<Person> plan_people(const Scene& scene, double duration_s, Rng& rng,
                                const PeopleOptions& o) {
  const FreeSpace fs(scene.room, scene.items, o.clearance);
  std::vector<Person> out;
  if (fs.cells().size() < 20) return out;
  const int n = rng.uniform_int(0, o.max_people);
  for (int k = 0; k < n; ++k) {
    Person p;
    p.height = rng.uniform(o.min_height, o.max_height);
    p.shoulder = rng.uniform(o.min_shoulder, o.max_shoulder);
    p.depth = rng.uniform(o.min_depth, o.max_depth);
    // A door to come in or go out through, if the person uses one.
    Eigen::Vector2d door_in(0, 0), door_out(0, 0);
    bool door = false;
    if (!scene.room.doors.empty() && rng.chance(o.door_p)) {
      const int d = rng.uniform_int(0, static_cast<int>(scene.room.doors.size()) - 1);
      door = door_points(scene.room, scene.room.doors[static_cast<std::size_t>(d)], fs, door_in,
                         door_out);
    }
    const bool enter = door && rng.chance(0.5);
    const bool leave = door && !enter;
    double t = enter ? rng.uniform(0.0, 0.6 * duration_s) : 0.0;
    Eigen::Vector2d cur = enter ? door_in : random_free(fs, rng);
    if (enter) {
      p.times.push_back(t);
      p.points.push_back(door_out);
      t += (door_in - door_out).norm() / rng.uniform(o.min_speed, o.max_speed);
    }
    p.times.push_back(t);
    p.points.push_back(cur);
    const double leave_after = leave ? rng.uniform(0.3, 0.9) * duration_s : duration_s;
    // Legs between waypoints until the scene's time (or the time to leave) is used up.
    for (int guard = 0; t < leave_after && guard < 64; ++guard) {
      Eigen::Vector2d goal = cur;
      for (int tries = 0; tries < 10; ++tries) {
        goal = random_free(fs, rng);
        if ((goal - cur).norm() >= 1.2) break;
      }
      const std::vector<Eigen::Vector2d> path = fs.path(cur, goal);
      if (path.size() < 2) continue;
      const double speed = rng.uniform(o.min_speed, o.max_speed);
      for (std::size_t i = 1; i < path.size(); ++i) {
        t += (path[i] - path[i - 1]).norm() / speed;
        p.times.push_back(t);
        p.points.push_back(path[i]);
      }
      cur = path.back();
      if (rng.chance(o.pause_p)) {
        t += rng.uniform(o.min_pause_s, o.max_pause_s);
        p.times.push_back(t);
        p.points.push_back(cur);
      }
    }
    if (leave) {
      const std::vector<Eigen::Vector2d> path = fs.path(cur, door_in);
      const double speed = rng.uniform(o.min_speed, o.max_speed);
      for (std::size_t i = 1; i < path.size(); ++i) {
        t += (path[i] - path[i - 1]).norm() / speed;
        p.times.push_back(t);
        p.points.push_back(path[i]);
      }
      t += (door_out - door_in).norm() / speed;
      p.times.push_back(t);
      p.points.push_back(door_out);
    }
    p.enters = enter;
    p.leaves = leave;
    out.push_back(std::move(p));
  }
  return out;
}

std::vector<Part> person_parts(const Person& p, const PersonPose& pose) {
  const double h = p.height;
  // Box yaw: local x across the shoulders, local y along the walking direction.
  const double yaw = pose.heading - 1.5707963267948966;
  const auto box = [&](double w, double d, double z0, double z1) {
    Part part;
    part.shape = Part::Shape::Box;
    part.centre = {pose.position.x(), pose.position.y(), 0.5 * (z0 + z1)};
    part.half = {0.5 * w, 0.5 * d, 0.5 * (z1 - z0)};
    part.yaw = yaw;
    part.label = kPerson;
    return part;
  };
  const auto cylinder = [&](double r, double z0, double z1) {
    Part part;
    part.shape = Part::Shape::Cylinder;
    part.centre = {pose.position.x(), pose.position.y(), 0.5 * (z0 + z1)};
    part.half = {r, r, 0.5 * (z1 - z0)};
    part.label = kPerson;
    return part;
  };
  return {box(0.7 * p.shoulder, 0.75 * p.depth, 0.0, 0.47 * h),
          box(p.shoulder, p.depth, 0.47 * h, 0.82 * h), cylinder(0.06, 0.82 * h, 0.87 * h),
          cylinder(0.095, 0.87 * h, h)};
}

void rasterise_people(LabelVolume& vol, const std::vector<Person>& people, double t) {
  for (const Person& p : people) {
    const PersonPose pose = p.at(t);
    if (!pose.present) continue;
    for (const Part& part : person_parts(p, pose)) rasterise_part(vol, part);
  }
}

}  // namespace occwm::synth
