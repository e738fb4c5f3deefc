#pragma once
// A checked safetensors reader (docs/export-format.md "safetensors, byte for byte"): the header
// length within the file, a JSON object without repeated names, known dtypes, non-negative
// shapes, offsets matching the shapes and the tensors covering the data exactly once.
// Refusals throw occwm::FormatError naming the file and the tensor.
#include <cstdint>
#include <filesystem>
#include <map>
#include <span>
#include <string>
#include <vector>

namespace occwm::convert {

struct SafeTensor {
  std::string dtype;  // "F32", "F16", ... as written
  std::vector<std::int64_t> shape;
  std::size_t offset = 0;  // absolute in SafetensorsFile::bytes
  std::size_t size = 0;
};

struct SafetensorsFile {
  std::string name;  // for messages
  std::vector<std::uint8_t> bytes;
  std::map<std::string, SafeTensor> tensors;
  std::map<std::string, std::string> metadata;

  std::span<const std::uint8_t> data(const SafeTensor& t) const {
    return std::span<const std::uint8_t>(bytes).subspan(t.offset, t.size);
  }
};

// Element size of a safetensors dtype name, 0 when unknown.
std::size_t safetensors_dtype_size(const std::string& dtype);

SafetensorsFile parse_safetensors(std::vector<std::uint8_t> bytes, const std::string& name);
SafetensorsFile read_safetensors(const std::filesystem::path& path);

}  // namespace occwm::convert
