#pragma once
// Exploration trajectories: a handheld / robot camera walking between waypoints over free
// floor, stopping, turning in place and looking around.
//
// Camera convention: camera-to-world with OpenCV camera axes (x right, y down, z forward),
// world z up. yaw is the heading of the optical axis in the floor plane (0 = +x, counter-
// clockwise), pitch > 0 tilts it down, roll turns the image about the optical axis.
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "occwm/synth/rng.h"
#include "occwm/synth/scene.h"

namespace occwm::synth {

struct CameraPose {
  Eigen::Vector3d position{0, 0, 0};
  double yaw = 0.0, pitch = 0.0, roll = 0.0;  // radians
  double time_s = 0.0;  // seconds since the first frame (the frame gaps times nominal_gap_s)
  [[nodiscard]] Eigen::Matrix3d rotation() const;  // columns: camera x, y, z in world axes
  [[nodiscard]] Eigen::Matrix4d cam_to_world() const;
  [[nodiscard]] Eigen::Vector2d heading() const;  // unit (cos yaw, sin yaw)
};

// Geodesic angle (radians) between two rotations.
double rotation_angle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b);

// Rates are per nominal frame gap. Like Occ-ScanNet's 100 frames drawn from a whole recording
// (on average about half a second of handheld motion apart, the spacing varying), every frame
// step lasts a random gap of min_gap..max_gap nominal gaps (mean 1) and every motion (walking,
// turning, sweeping, hand motion, pitch and height drift) scales with it.
struct TrajectoryOptions {
  double agent_radius = 0.3;                  // free-space clearance from walls and furniture
  double min_height = 1.1, max_height = 1.6;  // camera height above the floor
  double min_pitch_deg = 5.0, max_pitch_deg = 35.0;
  double min_gap = 0.55, max_gap = 1.45;  // time between frames, in nominal gaps
  double nominal_gap_s = 0.5;             // a nominal gap in seconds (Occ-ScanNet: ~0.5 s)
  double min_speed = 0.22;                // walking speed range, metres per nominal gap
  double max_speed = 0.38;
  double max_step = 0.38;                  // metres per frame at most while walking
  double max_yaw_rate_deg = 22.0;          // degrees per nominal gap
  double max_yaw_step_deg = 26.0;          // degrees of yaw per frame at most
  double hand_min = 0.08, hand_max = 0.2;  // hand motion while turning / looking (m per gap)
  // Free-looking pitch: 70% drawn from the lower part of the range up to this fraction of it.
  double shallow_share_span = 0.35;
  double look_up_p = 0.1;  // chance that a look-around sweeps the upper walls (min pitch)
};

// The floor cells an agent of the given radius can stand on: 0.08 m cells over the room,
// restricted to the largest 4-connected region.
class FreeSpace {
 public:
  FreeSpace(const Room& room, const std::vector<Item>& items, double radius);
  [[nodiscard]] bool free(const Eigen::Vector2d& p) const;
  [[nodiscard]] double clearance(const Eigen::Vector2d& p) const;  // 0 outside free cells
  [[nodiscard]] double area() const;                               // m^2 of free cells
  [[nodiscard]] bool line_free(const Eigen::Vector2d& a, const Eigen::Vector2d& b) const;
  [[nodiscard]] int cell_of(const Eigen::Vector2d& p) const;  // -1 outside the grid
  [[nodiscard]] Eigen::Vector2d centre(int cell) const;
  [[nodiscard]] const std::vector<int>& cells() const { return free_cells_; }
  // A* over 8-connected free cells, preferring cells away from obstacles; then shortened by
  // line-of-sight. Empty when no path exists.
  [[nodiscard]] std::vector<Eigen::Vector2d> path(const Eigen::Vector2d& from,
                                                  const Eigen::Vector2d& to) const;

 private:
  double cell_ = 0.08;
  double x0_ = 0, y0_ = 0;
  int nx_ = 0, ny_ = 0;
  std::vector<float> clearance_;  // per cell, metres to the nearest obstacle
  std::vector<std::uint8_t> ok_;  // per cell: in the largest free component
  std::vector<int> free_cells_;
};

// `frames` poses; empty when the room leaves too little free floor (under 1.5 m^2).
std::vector<CameraPose> make_trajectory(const Room& room, const std::vector<Item>& items, Rng& rng,
                                        int frames, const TrajectoryOptions& opts = {});

}  // namespace occwm::synth
