#pragma once
// One scene's occupancy sequence (.occseq files) in memory, and its reader and writer.
//
// Reading verifies the buffer with the FlatBuffers verifier and then checks its meaning: file
// identifier, supported version, grid spec, per-frame sizes, label range and rigid finite
// transforms. Any failure throws FormatError naming the file and the problem. Writing is
// atomic: a temporary file in the target directory, renamed over the target when complete.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "occwm/geometry.h"
#include "occwm/grid.h"

namespace occwm {

inline constexpr std::uint16_t kSequenceVersionMajor = 1;
// 1.1: the checksum trailer; 1.2: the observation channel (Frame::observed*) and frame times.
// Writers store 1.1 when no frame uses either, so ground-truth-only files keep their 1.1 bytes.
inline constexpr std::uint16_t kSequenceVersionMinor = 2;
inline constexpr std::uint16_t kSequenceVersionMinorNoObservation = 1;
inline constexpr const char* kSequenceExtension = ".occseq";

struct Intrinsics {
  float fx = 577.0f;
  float fy = 577.0f;
  float cx = 319.5f;
  float cy = 239.5f;
  int width = 640;
  int height = 480;
  bool operator==(const Intrinsics&) const = default;
};

struct Frame {
  std::uint32_t index = 0;
  std::vector<std::uint8_t> labels;   // grid.voxel_count() values
  std::vector<std::uint8_t> in_view;  // empty (absent) or grid.voxel_count() values of 0/1
  Mat4 cam_to_world = identity4();
  Mat4 grid_to_world = identity4();
  Intrinsics intrinsics;
  // What the robot's own perception gave (format 1.2): labels and the poses it believed. Empty /
  // nullopt = the ground truth above. Both poses are given together or not at all.
  std::vector<std::uint8_t> observed;
  std::optional<Mat4> observed_cam_to_world;
  std::optional<Mat4> observed_grid_to_world;
  // Seconds since the scene's first frame (format 1.2); -1 = not recorded.
  double time_s = -1.0;
  bool operator==(const Frame&) const = default;
};

// What a method is fed for a frame: the observed channel where the frame has one, else the
// ground truth.
inline std::span<const std::uint8_t> observed_labels(const Frame& f) {
  return f.observed.empty() ? std::span<const std::uint8_t>(f.labels)
                            : std::span<const std::uint8_t>(f.observed);
}
inline const Mat4& observed_cam_to_world(const Frame& f) {
  return f.observed_cam_to_world ? *f.observed_cam_to_world : f.cam_to_world;
}
inline const Mat4& observed_grid_to_world(const Frame& f) {
  return f.observed_grid_to_world ? *f.observed_grid_to_world : f.grid_to_world;
}
[[nodiscard]] inline bool has_observation(const Frame& f) {
  return !f.observed.empty() || f.observed_cam_to_world.has_value() ||
         f.observed_grid_to_world.has_value();
}
// True when a frame uses a field of format 1.2 (the observation channel or its time).
[[nodiscard]] inline bool uses_format_1_2(const Frame& f) {
  return has_observation(f) || f.time_s != -1.0;
}

struct ClassInfo {
  std::uint8_t id = 0;
  std::string name;
  std::array<std::uint8_t, 3> rgb{};
  bool operator==(const ClassInfo&) const = default;
};

struct Sequence {
  std::string scene_id;
  std::string split;
  std::string source;
  GridSpec grid;
  std::vector<ClassInfo> classes;  // defaults to the standard class table
  std::vector<Frame> frames;
  bool operator==(const Sequence&) const = default;
};

std::vector<ClassInfo> default_classes();
// The standard table + person (the people track's table, 13 classes).
std::vector<ClassInfo> classes_with_person();

// Label values of a sequence run 0..class_count(seq)-1 (or 255): its table's largest id + 1,
// 12 for a sequence without a table of its own (the standard one).
int class_count(const Sequence& seq);
int class_count(const std::vector<ClassInfo>& classes);

struct WriteOptions {
  // 9: measured on a synthetic scene, 50x faster to write than 19 for ~25% larger files
  // (about 300 KB per 100-frame scene).
  int zstd_level = 9;
};

// Serialise to bytes / parse from bytes. `name` labels error messages (a path or "<memory>").
std::vector<std::uint8_t> encode_sequence(const Sequence& seq, const WriteOptions& opts = {});
Sequence decode_sequence(std::span<const std::uint8_t> bytes, const std::string& name = "<memory>");

Sequence read_sequence(const std::filesystem::path& path);
void write_sequence(const std::filesystem::path& path, const Sequence& seq,
                    const WriteOptions& opts = {});

// Checks an in-memory sequence the way the reader checks a file; throws FormatError.
void validate_sequence(const Sequence& seq, const std::string& name = "<memory>");

// Sorted list of *.occseq files under dir (non-recursive), or dir itself if it is a file.
std::vector<std::filesystem::path> list_sequence_files(const std::filesystem::path& dir);

}  // namespace occwm
