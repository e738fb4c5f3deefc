// The observers' dispatch, the `view` observer and odometry drift (observer.h).
#include "occwm/synth/observer.h"

#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>
#include <string>

#include <Eigen/Geometry>

#include "occwm/geometry_eigen.h"
#include "occwm/synth/generator.h"
#include "occwm/synth/local_grid.h"
#include "occwm/synth/mono_observer.h"
#include "occwm/synth/rng.h"
#include "occwm/synth/visibility.h"

namespace occwm::synth {

std::string_view observer_name(ObserverKind k) {
  switch (k) {
    case ObserverKind::Gt:
      return "gt";
    case ObserverKind::View:
      return "view";
    case ObserverKind::Mono:
      return "mono";
  }
  return "?";
}

ObserverKind parse_observer(std::string_view s) {
  if (s == "gt") return ObserverKind::Gt;
  if (s == "view") return ObserverKind::View;
  if (s == "mono") return ObserverKind::Mono;
  throw std::invalid_argument("unknown observer \"" + std::string(s) +
                              "\" (choices: gt, view, mono)");
}

std::string describe(const ObserverOptions& o) {
  if (o.ground_truth()) return "";
  std::string out = "observer " + std::string(observer_name(o.kind));
  char buf[200];
  if (o.kind == ObserverKind::Mono) {
    std::snprintf(buf, sizeof buf, " (error scale %.3g)", o.mono.error_scale);
    out += buf;
  }
  if (o.drift) {
    std::snprintf(buf, sizeof buf,
                  ", odometry drift %.3g m / %.3g deg yaw / %.3g deg tilt per frame",
                  o.drift_opts.translation_m, o.drift_opts.yaw_deg, o.drift_opts.tilt_deg);
    out += buf;
  }
  return out;
}

VisibilityOptions visibility_options(const SynthOptions& opts) {
  VisibilityOptions vo;
  vo.rays_x = opts.rays_x;
  vo.rays_y = opts.rays_y;
  vo.max_range = opts.max_range;
  vo.max_incidence_deg = opts.max_incidence_deg;
  vo.grazing_keeps_free = opts.grazing_keeps_free;
  return vo;
}

namespace {

// Believed poses: D_t maps the true world onto the robot's believed one. D_0 = I; each frame adds
// a small rotation about the true camera centre (yaw about world z, tilt about x and y) and a
// translation, so the error of a pose relative to an earlier one grows like a random walk.
std::vector<Eigen::Matrix4d> drift_transforms(const SceneWorld& w, const DriftOptions& d) {
  Rng rng(derive_seed(w.seed, "odometry-drift", 0));
  const double deg = std::numbers::pi / 180.0;
  std::vector<Eigen::Matrix4d> out;
  Eigen::Matrix4d acc = Eigen::Matrix4d::Identity();
  for (std::size_t f = 0; f < w.poses.size(); ++f) {
    if (f > 0) {
      // Fixed draw order: yaw, tilt x, tilt y, then x, y, z.
      const double yaw = rng.normal() * d.yaw_deg * deg;
      const double tx = rng.normal() * d.tilt_deg * deg;
      const double ty = rng.normal() * d.tilt_deg * deg;
      const double dx = rng.normal() * d.translation_m;
      const double dy = rng.normal() * d.translation_m;
      const double dz = rng.normal() * d.translation_m / 3.0;
      const Eigen::Matrix3d r = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(ty, Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(tx, Eigen::Vector3d::UnitX()))
                                    .toRotationMatrix();
      const Eigen::Vector3d c = w.poses[f].position;
      Eigen::Matrix4d step = Eigen::Matrix4d::Identity();
      step.topLeftCorner<3, 3>() = r;
      step.topRightCorner<3, 1>() = c - r * c + Eigen::Vector3d(dx, dy, dz);
      acc = step * acc;
    }
    out.push_back(acc);
  }
  return out;
}

}  // namespace

void apply_observer(const SceneWorld& w, const SynthOptions& opts, Sequence& seq) {
  const ObserverOptions& o = opts.observer;
  if (o.ground_truth()) return;
  if (seq.frames.size() != w.poses.size()) {
    throw std::logic_error("synth: observer needs one frame per pose");
  }
  GridPlacement gp;
  gp.ahead = opts.grid_ahead;
  gp.yaw_aligned = opts.yaw_aligned_grid;
  gp.shared_lattice = opts.shared_lattice;
  gp.view_max_depth = opts.max_range;
  const VisibilityOptions vo = visibility_options(opts);
  LabelVolume scratch;
  for (std::size_t f = 0; f < seq.frames.size(); ++f) {
    Frame& fr = seq.frames[f];
    const CameraPose& pose = w.poses[f];
    // The room as it is at this frame: people where they are (they occlude, and are seen).
    const LabelVolume& world =
        o.kind == ObserverKind::Gt ? w.world : volume_at(w, w.world, f, scratch);
    if (o.kind == ObserverKind::View) {
      // The frame's own rays only: the union over one pose.
      const LabelVolume own = observe(world, {pose}, fr.intrinsics, vo);
      fr.observed = cut_local_grid(own, pose, fr.intrinsics, gp, seq.grid).labels;
    } else if (o.kind == ObserverKind::Mono) {
      fr.observed = mono_observation(w.seed, world, pose, fr.intrinsics, to_eigen(fr.grid_to_world),
                                     seq.grid, vo, o.mono, static_cast<std::uint64_t>(f));
    }
  }
  if (o.drift) {
    const auto d = drift_transforms(w, o.drift_opts);
    for (std::size_t f = 0; f < seq.frames.size(); ++f) {
      Frame& fr = seq.frames[f];
      fr.observed_cam_to_world = from_eigen(d[f] * to_eigen(fr.cam_to_world));
      fr.observed_grid_to_world = from_eigen(d[f] * to_eigen(fr.grid_to_world));
    }
  }
}

}  // namespace occwm::synth
