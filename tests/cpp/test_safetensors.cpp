#include "test_safetensors.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <stdexcept>

namespace occwm::testing {
namespace {

std::size_t elem_size(const std::string& d) {
  if (d == "F64" || d == "I64") return 8;
  if (d == "F32" || d == "I32") return 4;
  if (d == "F16" || d == "BF16" || d == "I16") return 2;
  if (d == "U8" || d == "I8" || d == "BOOL") return 1;
  throw std::runtime_error("safetensors: unknown dtype " + d);
}

double half_to_double(std::uint16_t h) {
  const int s = h >> 15, e = (h >> 10) & 31, m = h & 1023;
  double v;
  if (e == 0)
    v = std::ldexp(m, -24);
  else if (e == 31)
    v = m ? std::numeric_limits<double>::quiet_NaN() : std::numeric_limits<double>::infinity();
  else
    v = std::ldexp(m + 1024, e - 25);
  return s ? -v : v;
}

template <class T>
T load(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

}  // namespace

std::int64_t StTensor::numel() const {
  std::int64_t n = 1;
  for (auto d : shape) n *= d;
  return n;
}

std::vector<double> StTensor::values() const {
  const std::size_t n = static_cast<std::size_t>(numel());
  std::vector<double> v(n);
  const std::uint8_t* p = bytes.data();
  for (std::size_t i = 0; i < n; ++i) {
    if (dtype == "F32")
      v[i] = static_cast<double>(load<float>(p + 4 * i));
    else if (dtype == "F64")
      v[i] = load<double>(p + 8 * i);
    else if (dtype == "F16")
      v[i] = half_to_double(load<std::uint16_t>(p + 2 * i));
    else if (dtype == "I16")
      v[i] = load<std::int16_t>(p + 2 * i);
    else if (dtype == "I32")
      v[i] = load<std::int32_t>(p + 4 * i);
    else if (dtype == "I64")
      v[i] = static_cast<double>(load<std::int64_t>(p + 8 * i));
    else if (dtype == "U8")
      v[i] = p[i];
    else
      throw std::runtime_error("safetensors: cannot convert " + dtype);
  }
  return v;
}

std::vector<float> StTensor::floats() const {
  const auto v = values();
  std::vector<float> f(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) f[i] = static_cast<float>(v[i]);
  return f;
}

std::vector<std::int32_t> StTensor::ints() const {
  const auto v = values();
  std::vector<std::int32_t> f(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) f[i] = static_cast<std::int32_t>(v[i]);
  return f;
}

const StTensor& StFile::at(const std::string& name) const {
  auto it = tensors.find(name);
  if (it == tensors.end()) throw std::runtime_error("safetensors: no tensor " + name);
  return it->second;
}

StFile read_safetensors(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open " + path.string());
  std::vector<std::uint8_t> all((std::istreambuf_iterator<char>(in)),
                                std::istreambuf_iterator<char>());
  if (all.size() < 8) throw std::runtime_error("safetensors: truncated");
  const std::uint64_t n = load<std::uint64_t>(all.data());
  if (n > all.size() - 8) throw std::runtime_error("safetensors: header past the end");
  const auto header =
      nlohmann::json::parse(all.begin() + 8, all.begin() + 8 + static_cast<long>(n));
  const std::size_t data0 = 8 + n;
  StFile f;
  for (const auto& [name, v] : header.items()) {
    if (name == "__metadata__") {
      for (const auto& [k, m] : v.items()) f.metadata[k] = m.get<std::string>();
      continue;
    }
    StTensor t;
    t.dtype = v.at("dtype").get<std::string>();
    t.shape = v.at("shape").get<std::vector<std::int64_t>>();
    const auto off = v.at("data_offsets").get<std::vector<std::uint64_t>>();
    if (off.size() != 2 || off[0] > off[1] || data0 + off[1] > all.size() ||
        off[1] - off[0] != static_cast<std::uint64_t>(t.numel()) * elem_size(t.dtype))
      throw std::runtime_error("safetensors: bad offsets for " + name);
    t.bytes.assign(all.begin() + static_cast<long>(data0 + off[0]),
                   all.begin() + static_cast<long>(data0 + off[1]));
    f.tensors.emplace(name, std::move(t));
  }
  return f;
}

}  // namespace occwm::testing
