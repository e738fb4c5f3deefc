#pragma once
// Whole synthetic splits: scene planning (seeds, room types), parallel generation and the
// files on disk (DIR/train/*.occseq, DIR/val/*.occseq, DIR/index.json).
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "occwm/synth/generator.h"

namespace occwm::synth {

struct SplitSizes {
  int train = 0;
  int val = 0;
};

// tiny 4 / 2, mini 64 / 16, full 537 / 137 (the paper's). Throws std::runtime_error otherwise.
SplitSizes split_sizes(const std::string& split);

struct ScenePlan {
  std::string scene_id;  // scene_0000 ...: numbered through train, then val
  std::string part;      // "train" or "val"
  std::uint64_t seed = 0;
  RoomType type = RoomType::Bedroom;
  std::string file;  // relative to the output directory
};

// Scene seeds come from derive_seed(seed, part, i): train and val streams are disjoint. Room
// types are dealt from a shuffled deck of 10 per block of 10 scenes (office, bedroom, living 2
// each; dining, kitchen, meeting, lounge 1 each), so every block of 10 holds every type.
std::vector<ScenePlan> plan_split(const std::string& split, std::uint64_t seed);

struct DatasetOptions {
  std::string split = "tiny";
  std::uint64_t seed = 0;
  int threads = 0;  // 0: OpenMP's default
  int zstd_level = WriteOptions{}.zstd_level;
  SynthOptions scene;
  // "" (both parts) or "train" / "val": only that part's scenes are written and indexed (the
  // scenes are the same as in the whole split).
  std::string only_part;
};

struct DatasetResult {
  int scenes = 0;
  double seconds = 0.0;
  std::uintmax_t bytes = 0;
};

// Called after each finished scene (from one thread at a time).
using ProgressFn = std::function<void(int done, int total)>;

// Generates and writes a whole split. Files are written atomically; the index last. Throws
// std::runtime_error (bad split, output directory not writable) or the error of the first scene
// that failed.
DatasetResult write_dataset(const std::filesystem::path& out, const DatasetOptions& opts,
                            const ProgressFn& progress = {});

}  // namespace occwm::synth
