// What a loaded model says about itself (Model::info()): its file format version, name and
// provenance, grid, voxel size and class table, and the checksum of its weights.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "occwm/sequence.h"  // ClassInfo: the same class table entry as the sequence files

namespace occwm {

struct ModelInfo {
  uint32_t format_major = 0, format_minor = 0;
  std::string name, description, licence, preset;
  std::string provenance_json;  // dataset, split, steps, commands, metrics (JSON text)
  std::array<int, 3> grid{60, 60, 36};
  float voxel_size = 0.08f;
  std::vector<ClassInfo> classes;
  uint64_t checksum = 0;  // of the weight data, as `occwm inspect` prints it
};

}  // namespace occwm
