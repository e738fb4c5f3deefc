#pragma once
// The .occwm model file (schema/occwm.fbs, docs/model-format.md): the loader every runtime user
// goes through, and the few layout facts the converter shares with it.
//
// Loading verifies everything before a graph is returned: the FlatBuffers Verifier, then the
// semantic checks (indices, shapes x dtypes vs buffer bytes, alignment, unique names, sane and
// consistent hyperparameters, versions), then the checksum. There is no unverified path; a
// refused file throws occwm::FormatError naming the problem and where it is (file, block,
// tensor or byte offset). OS-level failures throw occwm::IoError.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "occwm/load_options.h"
#include "occwm/model_graph.h"

namespace occwm {

inline constexpr std::uint16_t kModelFormatMajor = 1;
// 1.1 added the optional geometry head (Model.geo_head); a file without one is written as 1.0,
// so that older readers keep loading every paper variant. 1.2 added the head's history of source
// frames and soft prior; a head that uses neither is written as 1.1. A reader refuses a geometry
// head of a newer minor than its own (its new fields would change the forecast). 1.3 added the
// aligned world model (Model.aligned, no tokenizer); files without it keep their minor. 1.4
// added its residual gate (AlignedHead.gate_power); an aligned model without one is 1.3.
inline constexpr std::uint16_t kModelFormatMinor = 4;
inline constexpr std::size_t kModelAlignment = 64;    // weight region and every buffer
inline constexpr std::size_t kModelTrailerSize = 16;  // "OCWMSUM1" + uint64 checksum
inline constexpr const char* kModelFileExtension = ".occwm";

// Maps the file read-only and uses the weights in place (ModelGraph::storage owns the mapping).
ModelGraph load_model(const std::filesystem::path& path, const LoadOptions& opts = {});

// Copies the bytes into a 64-byte aligned buffer the returned graph owns, then loads that.
ModelGraph load_model_from_memory(std::span<const std::uint8_t> bytes);

// One tensor of the file's tensor table, as stored (for `occwm inspect` and tests).
struct ModelTensorRecord {
  std::string name;
  std::string dtype;  // "f32", "f16", "bf16", "i8"
  std::vector<std::int64_t> shape;
  std::uint64_t offset = 0;          // absolute byte offset of the data in the file
  std::uint64_t size = 0;            // bytes
  std::vector<std::string> sources;  // exported tensors it was computed from (empty: copied)
};

struct ModelFileLayout {
  std::uint64_t file_size = 0;
  std::uint64_t flatbuffer_size = 0;  // bytes before the weight region (FlatBuffer + padding)
  std::uint64_t weights_offset = 0;
  std::uint64_t weights_size = 0;
  std::vector<ModelTensorRecord> tensors;  // in file order
};

// Metadata of the file that ModelGraph::info does not carry (for `occwm inspect`).
struct ModelFileMetadata {
  std::string converter;          // the tool that wrote the file
  int export_format_version = 0;  // model.json format_version of the source export
  int max_history = 0;            // frames of history the world model uses (0: no world model)
  int unknown_label = 255;
  std::string grid_axes;
  std::string pose_name, pose_definition;
  int pose_dim = 0;
  bool pose_used = false;
  std::vector<std::string> pose_fields;
  std::vector<float> pose_identity;
};

// A verified model together with its file layout.
struct ModelFile {
  ModelGraph graph;
  ModelFileMetadata metadata;
  ModelFileLayout layout;
};

// The same verification as load_model, keeping the tensor table and the layout.
ModelFile open_model_file(const std::filesystem::path& path, const LoadOptions& opts = {});
ModelFile open_model_file_from_memory(std::span<const std::uint8_t> bytes);

// The file checksum (docs/model-format.md "Checksum"): 64-bit, over `bytes`; the trailer stores
// it for every byte before the trailer.
std::uint64_t model_checksum(std::span<const std::uint8_t> bytes);

// The checksum of `body` when it equals `stored` (a trailer's); otherwise throws FormatError
// "<name>: checksum mismatch: ..." naming both sums. For the readers of the model file and the
// session snapshot, which share the checksum.
std::uint64_t verify_checksum(const std::string& name, std::span<const std::uint8_t> body,
                              std::uint64_t stored);

// Appends the trailer (magic + checksum of everything before it). For writers.
void append_model_trailer(std::vector<std::uint8_t>& bytes);

}  // namespace occwm
