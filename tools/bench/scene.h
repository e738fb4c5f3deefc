// The bench's inputs on disk and in memory: the scene every engine runs (a given sequence, or one
// synthetic scene generated in memory and written to a temporary file only when another engine,
// which reads files, needs it) and the temporary directory for the engines' exports and logs.
#pragma once

#include <filesystem>
#include <string>

#include "occwm/sequence.h"
#include "plan.h"

namespace occwm::bench {

inline constexpr int kGeneratedFrames = 40;  // enough for the window and the rollouts

struct BenchScene {
  Sequence seq;
  std::string path;            // for the engines that read a file
  std::string described;       // the report's "sequence"
  std::filesystem::path temp;  // removed with the scene (generated scenes only)
  BenchScene() = default;
  BenchScene(const BenchScene&) = delete;
  BenchScene& operator=(const BenchScene&) = delete;
  ~BenchScene();
};

// plan.sequence, or synth seed 1 with kGeneratedFrames frames (a file only if need_file).
void load_scene(const BenchPlan& plan, bool need_file, BenchScene& scene);

// A temporary directory, removed with it.
struct WorkDir {
  std::filesystem::path path;
  WorkDir();
  WorkDir(const WorkDir&) = delete;
  WorkDir& operator=(const WorkDir&) = delete;
  ~WorkDir();
};

}  // namespace occwm::bench
