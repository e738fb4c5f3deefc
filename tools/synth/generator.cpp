#include "occwm/synth/generator.h"
#include "occwm/geometry_eigen.h"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "occwm/synth/layout.h"
#include "occwm/synth/local_grid.h"
#include "occwm/synth/mono_observer.h"
#include "occwm/synth/raster.h"
#include "occwm/synth/rng.h"
#include "occwm/synth/room_builder.h"
#include "occwm/synth/visibility.h"

namespace occwm::synth {

double scene_voxel_size(const SynthOptions& opts) {
  const double v = static_cast<double>(kVoxelSize);
  const double n = std::round(v / opts.scene_voxel);
  if (!(opts.scene_voxel > 0.0) || n < 1.0 || n > 8.0 ||
      std::abs(n * opts.scene_voxel - v) > 1e-4 * v) {
    throw std::runtime_error("synth: scene voxel " + std::to_string(opts.scene_voxel) +
                             " m does not divide the 0.08 m grid voxel into 1..8 parts");
  }
  return v / n;
}

RoomType room_type_for_seed(std::uint64_t scene_seed) {
  // Same mix as the split planner's deck (dataset.cpp).
  static constexpr double kWeights[kNumRoomTypes] = {2, 2, 1, 2, 1, 1, 1};
  Rng rng(derive_seed(scene_seed, "room_type", 0));
  return static_cast<RoomType>(rng.weighted(kWeights));
}

SceneWorld build_world(std::uint64_t scene_seed, RoomType type, const SynthOptions& opts) {
  SceneWorld w;
  w.seed = scene_seed;
  // A room too cramped to walk through is redrawn (from the next attempt's stream).
  for (int attempt = 0; attempt < 20; ++attempt) {
    Rng room_rng(derive_seed(scene_seed, "room", static_cast<std::uint64_t>(attempt)));
    Rng layout_rng(derive_seed(scene_seed, "layout", static_cast<std::uint64_t>(attempt)));
    Rng walk_rng(derive_seed(scene_seed, "trajectory", static_cast<std::uint64_t>(attempt)));
    w.scene.room = build_room(room_rng, type);
    w.scene.items = furnish(w.scene.room, layout_rng);
    w.poses = make_trajectory(w.scene.room, w.scene.items, walk_rng, opts.frames);
    if (!w.poses.empty()) break;
  }
  if (w.poses.empty()) {
    throw std::runtime_error("synth: scene seed " + std::to_string(scene_seed) +
                             " found no walkable room in 20 attempts");
  }
  w.world = rasterise_structure(w.scene.room, scene_voxel_size(opts));
  rasterise_items(w.world, w.scene.items);
  w.observed = observe(w.world, w.poses, Intrinsics{}, visibility_options(opts));
  if (opts.people) {
    // Their own stream: the room, layout and trajectory draws stay as without people.
    Rng people_rng(derive_seed(scene_seed, "people", 0));
    w.people = plan_people(w.scene, w.poses.back().time_s + 1.0, people_rng, opts.people_opts);
  }
  return w;
}

const LabelVolume& volume_at(const SceneWorld& w, const LabelVolume& base, std::size_t f,
                             LabelVolume& scratch) {
  if (w.people.empty()) return base;
  scratch = base;
  rasterise_people(scratch, w.people, w.poses[f].time_s);
  return scratch;
}

Sequence make_sequence(const SceneWorld& w, const std::string& scene_id, const std::string& split,
                       const SynthOptions& opts) {
  Sequence s;
  s.scene_id = scene_id;
  s.split = split;
  s.source = describe(opts) + "; room " + std::string(room_type_name(w.scene.room.type)) +
             "; scene seed " + std::to_string(w.seed);
  s.classes = opts.people ? classes_with_person() : default_classes();
  GridPlacement gp;
  gp.ahead = opts.grid_ahead;
  gp.yaw_aligned = opts.yaw_aligned_grid;
  gp.shared_lattice = opts.shared_lattice;
  gp.view_max_depth = opts.max_range;
  const Intrinsics k{};
  LabelVolume scratch;
  for (std::size_t f = 0; f < w.poses.size(); ++f) {
    // The static part as observed over the scan; the people where they are at this frame.
    const LabelVolume& vol = volume_at(w, w.observed, f, scratch);
    LocalGrid g = cut_local_grid(vol, w.poses[f], k, gp, s.grid);
    Frame fr;
    fr.index = static_cast<std::uint32_t>(f);
    fr.labels = std::move(g.labels);
    fr.in_view = std::move(g.in_view);
    fr.cam_to_world = from_eigen(w.poses[f].cam_to_world());
    fr.grid_to_world = from_eigen(g.grid_to_world);
    fr.intrinsics = k;
    if (opts.people) fr.time_s = w.poses[f].time_s;
    s.frames.push_back(std::move(fr));
  }
  apply_observer(w, opts, s);
  return s;
}

std::string describe(const SynthOptions& opts) {
  char buf[400];
  std::snprintf(buf, sizeof buf,
                "occwm-synth v%d (procedural rooms; %d frames; scene voxel %.3f m; rays %dx%d to "
                "%.2f m, max incidence %.0f deg%s; grid %s, %s lattice, %.2f m ahead)",
                kGeneratorVersion, opts.frames, opts.scene_voxel, opts.rays_x, opts.rays_y,
                opts.max_range, opts.max_incidence_deg,
                opts.grazing_keeps_free ? "" : " (no free space)",
                opts.yaw_aligned_grid ? "yaw" : "world", opts.shared_lattice ? "shared" : "frame",
                opts.grid_ahead);
  std::string out = buf;
  const std::string obs = describe(opts.observer);
  if (!obs.empty()) out += "; " + obs;
  if (opts.people) out += "; people (0-" + std::to_string(opts.people_opts.max_people) + ")";
  return out;
}

Sequence generate_scene(std::uint64_t scene_seed, const std::string& scene_id,
                        const std::string& split, const SynthOptions& opts) {
  return generate_scene(scene_seed, scene_id, split, opts, room_type_for_seed(scene_seed));
}

Sequence generate_scene(std::uint64_t scene_seed, const std::string& scene_id,
                        const std::string& split, const SynthOptions& opts, RoomType type) {
  return make_sequence(build_world(scene_seed, type, opts), scene_id, split, opts);
}

}  // namespace occwm::synth
