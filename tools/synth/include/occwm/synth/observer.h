#pragma once
// Observers: what a robot's own perception gives for each frame, beside the ground truth
// (the sequence format's observation channel, Frame::observed*). docs/synthetic-benchmark.md
// "Observers" documents each model and its calibration.
//
// - gt: none (the frame's ground-truth grid is what methods see; files byte for byte as before).
// - view (a depth camera): the frame's own ray cast only, no noise: free space up to the first
//   surface and that surface, 255 everywhere else.
// - mono (a monocular semantic scene completion network, as EmbodiedOcc / ISO / MonoScene): every
//   voxel of the box labelled. In view, the frame's own ray cast with a range-dependent depth
//   error correlated across neighbouring pixels; out of view and behind surfaces, a completion of
//   the true room with the errors such networks make; then thin and small objects missed,
//   surfaces thickened or eroded, spurious occupancy near surfaces, and look-alike classes
//   confused, each in spatially coherent patches.
// - odometry drift (with any observer): the poses the robot believes follow the true ones with a
//   random-walk error; the labels stay where the camera saw them (the grid moves with the
//   believed camera).
// Every draw comes from streams derived from the scene seed, so a seed gives the same bytes.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "occwm/sequence.h"

namespace occwm::synth {

enum class ObserverKind : int { Gt = 0, View, Mono };
std::string_view observer_name(ObserverKind k);
// "gt" | "view" | "mono"; throws std::invalid_argument naming the choices otherwise.
ObserverKind parse_observer(std::string_view s);

// The monocular network model. error_scale scales every error rate and magnitude together: 1 is
// calibrated to EmbodiedOcc's input quality on mini val (43 IoU / 31 mIoU against the ground
// truth's known voxels), kMonoRoboOccScale to RoboOcc's (45.78 / 32.55).
struct MonoOptions {
  double error_scale = 1.0;
  // In view: depth error sigma = depth_rel * d (+ per-pixel share), correlated over image cells
  // of depth_cell_px pixels.
  double depth_rel = 0.05;
  double depth_pixel_share = 0.3;
  double depth_cell_px = 80.0;
  // Patches (value noise over the world, metres) in which the network errs the same way in
  // every frame, and a per-frame share of them.
  double patch_m = 0.6;
  double frame_share = 0.4;
  // Fractions of patches affected (before error_scale).
  double miss_small = 0.25;   // thin / small objects (objects, tvs, chair legs) dropped
  double miss_object = 0.20;  // whole furniture pieces missing out of view
  double smear = 0.30;        // furniture dilated by a voxel (smeared) out of view
  double thicken = 0.20;      // surfaces one voxel thicker
  double erode = 0.10;        // surfaces one voxel thinner (holes where one voxel thick)
  double spurious = 0.25;     // free voxels next to a surface turned occupied
  double confuse = 0.10;      // look-alike classes swapped
  double shift_vox = 1.0;     // out of view: completion displaced by up to this many voxels
  double far_extra = 0.5;     // error rates grow by this share per metre beyond the view
};
inline constexpr double kMonoRoboOccScale = 0.9;

// Visual-odometry drift: a random walk of the believed pose about the true one, per frame
// (figures in docs/synthetic-benchmark.md "Odometry drift").
struct DriftOptions {
  double translation_m = 0.01;  // std of the per-frame translation step (x, y; z a third)
  double yaw_deg = 0.3;         // std of the per-frame yaw step
  double tilt_deg = 0.05;       // std of the per-frame pitch / roll step (gravity keeps them)
};

struct ObserverOptions {
  ObserverKind kind = ObserverKind::Gt;
  bool drift = false;
  MonoOptions mono;
  DriftOptions drift_opts;
  // True when files carry no observation channel (gt without drift).
  [[nodiscard]] bool ground_truth() const { return kind == ObserverKind::Gt && !drift; }
};

// A description for Sequence::source and index.json ("" for ground_truth()).
std::string describe(const ObserverOptions& o);

}  // namespace occwm::synth
