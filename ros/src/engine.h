// The node's view of the occwm runtime, in C++17 terms: ROS 1's message headers do not compile
// as C++20 (they use std::allocator<void>::rebind), the runtime's C++ API needs C++20 (std::span).
// engine.cpp is the only C++20 file of the node; it wraps a Model and one Session.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace occwm::ros_node {

using Matrix = std::array<double, 16>;  // row-major 4x4

struct Pose {  // occwm::FramePose
  Matrix cam_to_world{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  Matrix grid_to_world{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
};

struct ModelFacts {
  std::string name;
  std::array<int, 3> grid{60, 60, 36};
  float voxel_size = 0.08f;
  int voxel_count = 0;
  int num_classes = 0;
  std::vector<std::array<std::uint8_t, 3>> colours;  // per class id
};

struct EngineCounts {
  int frames_observed = 0, world_steps = 0;
  std::string last_observe;  // occwm::observe_outcome_name
  bool reset_by_pose_jump = false;
  int pose_jump_resets = 0, unknown_frames_skipped = 0;
};

class Engine {
 public:
  // Throws std::exception (a message) for a bad model or parameters.
  Engine(const std::string& model_path, int threads, const std::string& precision);
  ~Engine();
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;

  [[nodiscard]] const ModelFacts& facts() const { return facts_; }
  [[nodiscard]] EngineCounts counts() const;
  [[nodiscard]] std::string precision() const;
  [[nodiscard]] bool runs_world_model() const;
  // "" or why the session refused the frame (it is then unchanged).
  std::string observe(const std::vector<std::uint8_t>& labels, const Pose& pose);
  // Labels of poses.size() frames (predict for one, a rollout for more) into `out`; "" or why.
  std::string forecast(const std::vector<Pose>& poses, std::vector<std::uint8_t>& out);
  // Throw std::exception with the runtime's message (snapshot.h).
  void save_snapshot(const std::string& path) const;
  void restore_snapshot(const std::string& path);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  ModelFacts facts_;
};

}  // namespace occwm::ros_node
