// A small, test-only reader of the safetensors files in tests/golden (docs/export-format.md).
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace occwm::testing {

struct StTensor {
  std::string dtype;  // F32 F16 I16 I32 U8 ...
  std::vector<std::int64_t> shape;
  std::vector<std::uint8_t> bytes;

  [[nodiscard]] std::int64_t numel() const;
  // Converted element values (F32, F16, F64, I16, I32, I64, U8).
  [[nodiscard]] std::vector<double> values() const;
  [[nodiscard]] std::vector<float> floats() const;
  [[nodiscard]] std::vector<std::int32_t> ints() const;
};

struct StFile {
  std::map<std::string, StTensor> tensors;
  std::map<std::string, std::string> metadata;
  [[nodiscard]] const StTensor& at(const std::string& name) const;
  [[nodiscard]] bool has(const std::string& name) const { return tensors.count(name) > 0; }
};

// Throws std::runtime_error on a malformed file.
StFile read_safetensors(const std::filesystem::path& path);

}  // namespace occwm::testing
