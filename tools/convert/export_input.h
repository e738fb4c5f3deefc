#pragma once
// An export directory read and cross-checked: model.json, the tokenizer's safetensors and, when
// model.json has a world model, the world model's.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>

#include "occwm/convert/safetensors.h"

namespace occwm::convert {

inline constexpr int kExportFormatVersion = 1;

struct ExportInput {
  std::filesystem::path dir;
  nlohmann::json doc;                        // model.json
  std::optional<SafetensorsFile> tokenizer;  // absent for an aligned model (config.aligned)
  std::optional<SafetensorsFile> world;
  std::optional<SafetensorsFile> geo;  // the roboocc-geo head, when model.json has "geo_head"
};

ExportInput read_export(const std::filesystem::path& dir);

}  // namespace occwm::convert
