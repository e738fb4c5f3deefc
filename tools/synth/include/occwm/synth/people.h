#pragma once
// People who share the room with the robot (`occwm synth --people`, the `people` track): 0-3 per
// scene with human sizes, walking between free-floor waypoints around the furniture, pausing,
// turning, entering and leaving through the doors. docs/synthetic-benchmark.md "People".
//
// The static scene keeps its rules (visibility of the static room, its union over the frames);
// the ground truth of frame t adds each person where they are at t (label kPerson), and the
// observers see them in the frame's own rays (they occlude what is behind them).
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "occwm/synth/rng.h"
#include "occwm/synth/scene.h"
#include "occwm/synth/volume.h"

namespace occwm::synth {

struct PeopleOptions {
  int max_people = 3;                         // 0..max_people per scene, uniform
  double min_height = 1.5, max_height = 1.9;  // metres
  double min_shoulder = 0.4, max_shoulder = 0.5;
  double min_depth = 0.22, max_depth = 0.3;  // chest depth
  double min_speed = 0.6, max_speed = 1.4;   // walking speed, m/s (drawn per leg)
  double pause_p = 0.4;                      // chance of a pause at a waypoint
  double min_pause_s = 1.0, max_pause_s = 6.0;
  double door_p = 0.5;      // chance that a person enters or leaves through a door
  double clearance = 0.25;  // metres kept from walls and furniture while walking
};

// Where a person is at one time.
struct PersonPose {
  bool present = false;
  Eigen::Vector2d position{0, 0};
  double heading = 0.0;  // radians, the walking direction
};

struct Person {
  double height = 1.7, shoulder = 0.45, depth = 0.25;
  // The walk: timed waypoints (seconds, floor positions), linear in between; present from
  // times.front() to times.back() when enters/leaves, else always (held at the ends).
  std::vector<double> times;
  std::vector<Eigen::Vector2d> points;
  bool enters = false, leaves = false;
  [[nodiscard]] PersonPose at(double t) const;
};

// Plans the people of a scene for `duration_s` seconds (deterministic in rng).
std::vector<Person> plan_people(const Scene& scene, double duration_s, Rng& rng,
                                const PeopleOptions& opts = {});

// The solids of a person at a pose: legs, torso, neck and head, labelled kPerson.
std::vector<Part> person_parts(const Person& p, const PersonPose& pose);

// Paints every person present at time t into the volume (their voxels become kPerson).
void rasterise_people(LabelVolume& vol, const std::vector<Person>& people, double t);

}  // namespace occwm::synth
