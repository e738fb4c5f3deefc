// GraphReader: hyperparameter and tensor checks shared by every block reader.
#include <cmath>
#include <string>

#include "format/model_file/internal.h"
#include "occwm/error.h"

namespace occwm::detail {

const char* dtype_name(fbm::DType t) {
  switch (t) {
    case fbm::DType::F32:
      return "f32";
    case fbm::DType::F16:
      return "f16";
    case fbm::DType::BF16:
      return "bf16";
    case fbm::DType::I8:
      return "i8";
  }
  return "unknown";
}

std::string shape_str(const std::vector<std::int64_t>& shape) {
  std::string s = "[";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) s += ", ";
    s += std::to_string(shape[i]);
  }
  return s + "]";
}

std::string printable(const std::string& s) {
  constexpr std::size_t kMax = 200;
  std::string out;
  for (std::size_t i = 0; i < s.size() && i < kMax; ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    out += (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
  }
  if (s.size() > kMax) out += "...";
  return out;
}

void GraphReader::fail(const std::string& where, const std::string& what) const {
  throw FormatError(file_ + ": " + where + ": " + what);
}

int GraphReader::in_range(const std::string& where, const char* field, std::int64_t value,
                          std::int64_t lo, std::int64_t hi) const {
  if (value < lo || value > hi) {
    fail(where, std::string(field) + " = " + std::to_string(value) + " is outside " +
                    std::to_string(lo) + ".." + std::to_string(hi));
  }
  return static_cast<int>(value);
}

void GraphReader::expect(const std::string& where, const char* field, std::int64_t value,
                         std::int64_t expected, const char* why) const {
  if (expected >= 0 && value != expected) {
    fail(where, std::string(field) + " = " + std::to_string(value) + ", expected " +
                    std::to_string(expected) + " (" + why + ")");
  }
}

float GraphReader::eps(const std::string& where, const char* field, float value) const {
  if (!std::isfinite(value) || !(value > 0.0f) || !(value < 1.0f)) {
    fail(where,
         std::string(field) + " = " + std::to_string(value) + " is not a small positive number");
  }
  return value;
}

TensorView GraphReader::tensor(const std::string& where, const char* field, std::int32_t index,
                               const std::vector<std::int64_t>& shape) {
  if (index < 0) fail(where, std::string("tensor ") + field + " is missing");
  if (static_cast<std::size_t>(index) >= tensors_.size()) {
    fail(where, std::string("tensor ") + field + " refers to tensor " + std::to_string(index) +
                    " of " + std::to_string(tensors_.size()));
  }
  TensorSlot& t = tensors_[static_cast<std::size_t>(index)];
  const std::string what = std::string("tensor ") + field + " ('" + printable(t.name) + "')";
  if (t.used) fail(where, what + " is already used by another block");
  if (t.dtype != fbm::DType::F32) {
    fail(where, what + " has dtype " + dtype_name(t.dtype) + "; this runtime reads f32 only");
  }
  if (t.shape != shape) {
    fail(where, what + " has shape " + shape_str(t.shape) + ", expected " + shape_str(shape));
  }
  t.used = true;
  TensorView v;
  v.data = static_cast<const float*>(static_cast<const void*>(t.data));
  v.shape = t.shape;
  v.name = t.name;
  return v;
}

void GraphReader::check_all_used() const {
  for (std::size_t i = 0; i < tensors_.size(); ++i) {
    const TensorSlot& t = tensors_[i];
    if (!t.used) {
      throw FormatError(file_ + ": tensor " + std::to_string(i) + " ('" + printable(t.name) +
                        "') is not used by any block");
    }
  }
}

}  // namespace occwm::detail
