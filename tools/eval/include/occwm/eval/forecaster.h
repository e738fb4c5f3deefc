#pragma once
// The interface every forecaster implements (the geometric baselines now, a learned world model
// later), so one evaluation loop (protocol.h) serves them all.
//
// Per scene the loop calls use_classes(table) and reset(grid), then observe() for each history
// frame in time order and forecast() for the next frame given its pose. Observations and the pose
// are the only inputs: a forecaster never sees the ground truth of the frame it forecasts.
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "occwm/geometry.h"
#include "occwm/grid.h"
#include "occwm/sequence.h"

namespace occwm::eval {

// What the robot knows about a frame before seeing it: where its camera and grid will be.
struct Pose {
  std::uint32_t index = 0;  // Frame::index
  Mat4 cam_to_world = identity4();
  Mat4 grid_to_world = identity4();
  Intrinsics intrinsics;
};

// The true pose of a frame, and the pose the robot believed (the observation channel's, the
// true one where the frame has none): methods are given the observed one.
Pose pose_of(const Frame& f);
Pose observed_pose_of(const Frame& f);

// One frame of history. The spans are valid only during the observe() call: a forecaster that
// needs the labels later copies them.
struct Observation {
  Pose pose;
  std::span<const std::uint8_t> labels;   // grid.voxel_count() values, 0..11 or 255
  std::span<const std::uint8_t> in_view;  // empty, or grid.voxel_count() values of 0/1
  // True when the labels are this forecaster's own earlier forecast (autoregressive rollout);
  // a learned model may then reuse its internal state (e.g. predicted tokens) instead.
  bool predicted = false;
};

class Forecaster {
 public:
  virtual ~Forecaster() = default;
  [[nodiscard]] virtual std::string name() const = 0;
  // The class table of the data about to be evaluated (the protocol calls it before reset()).
  // A forecaster that cannot forecast this table throws std::invalid_argument naming both.
  virtual void use_classes(const std::vector<ClassInfo>& classes) { (void)classes; }
  // Starts a new scene with this grid; forgets all history.
  virtual void reset(const GridSpec& grid) = 0;
  virtual void observe(const Observation& obs) = 0;
  // Writes the forecast of the frame at `next` into out (grid.voxel_count() labels, 0..11; never
  // 255). Called only after at least one observe() since reset().
  virtual void forecast(const Pose& next, std::span<std::uint8_t> out) = 0;
};

// Makes a fresh forecaster; the evaluation loop calls it once per scene (possibly from several
// threads at once, each using its own instance).
using ForecasterFactory = std::function<std::unique_ptr<Forecaster>()>;

}  // namespace occwm::eval
