#pragma once
// Procedural indoor scenes and exploration trajectories: the synthetic occupancy benchmark.
//
// One scene = one room (floor plan, walls, doors, windows, furniture) rasterised into a world
// label volume at 0.04 m, a camera trajectory through it, the union of what every frame's rays
// observed, and per-frame local grids voxelised from that observed volume, each on its own
// lattice (docs/synthetic-benchmark.md).
#include <cstdint>
#include <string>
#include <vector>

#include "occwm/sequence.h"
#include "occwm/synth/observer.h"
#include "occwm/synth/people.h"
#include "occwm/synth/scene.h"
#include "occwm/synth/trajectory.h"
#include "occwm/synth/volume.h"

namespace occwm::synth {

inline constexpr int kGeneratorVersion = 2;

struct SynthOptions {
  int frames = 100;               // frames per scene
  bool yaw_aligned_grid = false;  // default: local grid axis-aligned with the world (as real data)
  // Default: every frame's grid on its own (unsnapped, camera-derived) lattice, as the real data.
  // true: origins rounded to the world's 0.08 m lattice, every frame an exact crop of one
  // scene-wide volume (the generator's version-1 placement; for tests and comparisons).
  bool shared_lattice = false;
  // Voxel of the scene's world and observed volumes (metres): 0.08 m must be a whole multiple
  // of it. 0.04: every output voxel owns 2 x 2 x 2 scene voxels (local_grid.h).
  double scene_voxel = 0.04;
  // Visibility: rays per frame and their range. 240 x 180 reaches 94 % of the 0.04 m surface
  // voxels that one ray per pixel reaches at 4-5 m (160 x 120: 89 %, 320 x 240: 97 %).
  int rays_x = 240;
  int rays_y = 180;
  double max_range = 5.0;
  // Optional depth-sensor model: hits steeper than this (ray vs surface normal) return no depth
  // (90: off, the default). grazing_keeps_free: the free space in front of such a hit still
  // counts as observed.
  double max_incidence_deg = 90.0;
  bool grazing_keeps_free = true;
  // Local grid: box centre this far ahead of the camera (horizontally).
  double grid_ahead = 2.0;
  // What the robot observed beside the ground truth (observer.h): the ground truth by default.
  ObserverOptions observer;
  // People walking in the room (people.h, `--people`): off by default. With people every frame
  // records its time and the class table gains `person`.
  bool people = false;
  PeopleOptions people_opts;
};

// Everything about one generated scene, before it is cut into frames.
struct SceneWorld {
  std::uint64_t seed = 0;
  Scene scene;
  LabelVolume world;     // ground-truth labels (0 empty) of the whole scene
  LabelVolume observed;  // world labels where any frame's rays reached, 255 elsewhere
  std::vector<CameraPose> poses;
  std::vector<Person> people;  // SynthOptions::people
};

// The scene volume at frame f: `base` (the world or the observed volume) with the people present
// at the frame's time painted in; `base` itself when the scene has no people.
const LabelVolume& volume_at(const SceneWorld& w, const LabelVolume& base, std::size_t f,
                             LabelVolume& scratch);

// The scene volumes' voxel: 0.08 m / round(0.08 / opts.scene_voxel), exactly. Throws
// std::runtime_error when scene_voxel does not divide 0.08 m into 1..8 parts.
double scene_voxel_size(const SynthOptions& opts);

// The room type a scene seed draws when none is given.
RoomType room_type_for_seed(std::uint64_t scene_seed);

SceneWorld build_world(std::uint64_t scene_seed, RoomType type, const SynthOptions& opts = {});
Sequence make_sequence(const SceneWorld& w, const std::string& scene_id, const std::string& split,
                       const SynthOptions& opts = {});

// A description of the generator version and settings (Sequence::source).
std::string describe(const SynthOptions& opts);

// Generates one scene's sequence, deterministically from scene_seed (and the room type).
Sequence generate_scene(std::uint64_t scene_seed, const std::string& scene_id,
                        const std::string& split, const SynthOptions& opts = {});
Sequence generate_scene(std::uint64_t scene_seed, const std::string& scene_id,
                        const std::string& split, const SynthOptions& opts, RoomType type);

}  // namespace occwm::synth
