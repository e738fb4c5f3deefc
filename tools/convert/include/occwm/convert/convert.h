#pragma once
// Reference export directory (docs/export-format.md: model.json + tokenizer.safetensors
// [+ world_model.safetensors]) -> one .occwm model file (docs/model-format.md).
//
// Strict: every tensor the graph needs must be present with its exact shape and dtype F32, and
// every tensor of the export must be consumed; otherwise occwm::FormatError lists every
// offending name. Constant parts are rewritten exactly once here (BatchNorm -> per-channel
// affine, |e_k|^2, the token embedding table), in double precision rounded to float.
// Deterministic: the same export and options give the same bytes. The result is checked with
// the runtime's own loader before it is returned.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace occwm::convert {

struct ConvertOptions {
  std::string name;             // empty: "<preset>-<variant>"
  std::string description;      // empty: generated from the preset and variant
  std::string licence;          // empty: "unspecified"
  std::string provenance_json;  // a JSON object merged over model.json's provenance (its keys win)
};

std::vector<std::uint8_t> convert_export(const std::filesystem::path& export_dir,
                                         const ConvertOptions& options = {});

}  // namespace occwm::convert
