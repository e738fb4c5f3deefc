#pragma once
// Shared by the model file tests: where the fixture's models and exports are, and an editor
// that decodes a model file's FlatBuffer to JSON (flatbuffers' own parser and the schema), lets
// a test change it, and rebuilds a file with a fresh layout and trailer.
#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <vector>

namespace occwm::test {

std::filesystem::path models_dir();
std::filesystem::path model_path(const std::string& preset_variant);  // e.g. "small-roboocc"
std::filesystem::path export_dir(const std::string& preset, const std::string& variant);
std::vector<std::uint8_t> file_bytes(const std::filesystem::path& p);
// A path in the temporary directory unique to this process (tests run in parallel).
std::filesystem::path temp_path(const std::string& name);

// Replaces the trailer of a complete file (or appends one with `has_trailer` false).
void reseal(std::vector<std::uint8_t>& file, bool has_trailer = true);

class ModelFileEditor {
 public:
  explicit ModelFileEditor(std::span<const std::uint8_t> file);

  nlohmann::ordered_json root;        // the FlatBuffer, as flatc would print it
  std::vector<std::uint8_t> weights;  // the weight region

  // FlatBuffer from `root` (weights_offset recomputed), padding, weights, trailer.
  std::vector<std::uint8_t> build() const;
  // Just the FlatBuffer encoding of `root` as it stands.
  std::vector<std::uint8_t> encode() const;

  // Index of the tensor named `name` in root["tensors"].
  int tensor_index(const std::string& name) const;
};

// The loader's FormatError message for `bytes`, or "" when the file loads.
std::string load_refusal(std::span<const std::uint8_t> bytes);

// Runs the occwm CLI; returns the exit status, stdout+stderr in `output`.
int run_cli(const std::string& args, std::string& output);

}  // namespace occwm::test
