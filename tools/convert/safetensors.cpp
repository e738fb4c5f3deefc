// The checked safetensors reader.
#include "occwm/convert/safetensors.h"

#include <algorithm>
#include <cstring>
#include <nlohmann/json.hpp>
#include <set>
#include <tuple>

#include "occwm/error.h"
#include "occwm/file_io.h"

namespace occwm::convert {
namespace {

using nlohmann::json;

constexpr std::uint64_t kMaxHeader = 100ull * 1024 * 1024;
constexpr std::uint64_t kMaxDimension = std::uint64_t{1} << 40;

[[noreturn]] void fail(const std::string& name, const std::string& what) {
  throw FormatError(name + ": " + what);
}

// A non-negative JSON integer, or nothing.
bool as_count(const json& v, std::uint64_t& out) {
  if (v.is_number_unsigned()) {
    out = v.get<std::uint64_t>();
    return true;
  }
  if (v.is_number_integer() && v.get<std::int64_t>() >= 0) {
    out = static_cast<std::uint64_t>(v.get<std::int64_t>());
    return true;
  }
  return false;
}

json parse_header(std::span<const std::uint8_t> text, const std::string& name) {
  // Repeated tensor names would silently shadow each other in a JSON object: refuse them.
  std::set<std::string> keys;
  std::string repeated;
  auto cb = [&](int depth, json::parse_event_t event, json& parsed) {
    if (event == json::parse_event_t::key && depth == 1) {
      const auto k = parsed.get<std::string>();
      if (!keys.insert(k).second && repeated.empty()) repeated = k;
    }
    return true;
  };
  json header;
  try {
    header = json::parse(text.begin(), text.end(), cb);
  } catch (const json::exception& e) {
    fail(name, std::string("header is not valid JSON (") + e.what() + ")");
  }
  if (!repeated.empty()) fail(name, "header names tensor '" + repeated + "' more than once");
  if (!header.is_object()) fail(name, "header is not a JSON object");
  return header;
}

}  // namespace

std::size_t safetensors_dtype_size(const std::string& dtype) {
  static const std::pair<const char*, std::size_t> kSizes[] = {
      {"F64", 8}, {"F32", 4}, {"F16", 2}, {"BF16", 2}, {"I64", 8},
      {"I32", 4}, {"I16", 2}, {"I8", 1},  {"U8", 1},   {"BOOL", 1}};
  for (const auto& [n, s] : kSizes) {
    if (dtype == n) return s;
  }
  return 0;
}

SafetensorsFile parse_safetensors(std::vector<std::uint8_t> bytes, const std::string& name) {
  SafetensorsFile f;
  f.name = name;
  if (bytes.size() < 8) {
    fail(name, "truncated: " + std::to_string(bytes.size()) + " bytes, too short for a header");
  }
  std::uint64_t n = 0;
  std::memcpy(&n, bytes.data(), 8);
  if (n > kMaxHeader || n > bytes.size() - 8) {
    fail(name, "header length " + std::to_string(n) + " exceeds the file (" +
                   std::to_string(bytes.size()) + " bytes)");
  }
  const json header = parse_header(std::span<const std::uint8_t>(bytes).subspan(8, n), name);
  const std::size_t data_start = 8 + static_cast<std::size_t>(n);
  const std::size_t data_size = bytes.size() - data_start;

  std::vector<std::tuple<std::uint64_t, std::uint64_t, std::string>> spans;
  for (const auto& [key, e] : header.items()) {
    if (key == "__metadata__") {
      if (e.is_null()) continue;
      if (!e.is_object()) fail(name, "__metadata__ is not an object");
      for (const auto& [mk, mv] : e.items()) {
        if (!mv.is_string()) fail(name, "__metadata__ value '" + mk + "' is not a string");
        f.metadata[mk] = mv.get<std::string>();
      }
      continue;
    }
    const std::string where = "tensor '" + key + "'";
    if (!e.is_object()) fail(name, where + ": entry is not an object");
    const auto dt = e.find("dtype");
    if (dt == e.end() || !dt->is_string() || safetensors_dtype_size(dt->get<std::string>()) == 0) {
      fail(name, where + ": dtype is missing or unknown");
    }
    SafeTensor t;
    t.dtype = dt->get<std::string>();
    const auto sh = e.find("shape");
    if (sh == e.end() || !sh->is_array()) fail(name, where + ": shape is missing");
    std::uint64_t bytes_needed = safetensors_dtype_size(t.dtype);
    for (const auto& d : *sh) {
      std::uint64_t v = 0;
      if (!as_count(d, v) || v > kMaxDimension) {
        fail(name, where + ": shape " + sh->dump() + " is not a list of non-negative integers");
      }
      if (__builtin_mul_overflow(bytes_needed, v, &bytes_needed)) {
        fail(name, where + ": shape " + sh->dump() + " overflows");
      }
      t.shape.push_back(static_cast<std::int64_t>(v));
    }
    const auto off = e.find("data_offsets");
    std::uint64_t begin = 0, end = 0;
    if (off == e.end() || !off->is_array() || off->size() != 2 || !as_count((*off)[0], begin) ||
        !as_count((*off)[1], end) || end < begin) {
      fail(name, where + ": data_offsets are not [begin, end]");
    }
    if (end - begin != bytes_needed) {
      fail(name, where + ": data_offsets " + off->dump() + " span " + std::to_string(end - begin) +
                     " bytes, its shape " + sh->dump() + " x " + t.dtype + " needs " +
                     std::to_string(bytes_needed));
    }
    if (end > data_size) {
      fail(name, where + ": data_offsets " + off->dump() + " reach past the data (" +
                     std::to_string(data_size) + " bytes)");
    }
    t.offset = data_start + static_cast<std::size_t>(begin);
    t.size = static_cast<std::size_t>(end - begin);
    spans.emplace_back(begin, end, key);
    f.tensors.emplace(key, std::move(t));
  }
  std::sort(spans.begin(), spans.end());
  std::uint64_t at = 0;
  for (const auto& [begin, end, key] : spans) {
    if (begin != at) {
      fail(name, "tensor '" + key + "' starts at data offset " + std::to_string(begin) +
                     ", expected " + std::to_string(at) + (begin < at ? " (overlap)" : " (gap)"));
    }
    at = end;
  }
  if (at != data_size) {
    fail(name, "the data is " + std::to_string(data_size) + " bytes, the tensors cover " +
                   std::to_string(at));
  }
  f.bytes = std::move(bytes);
  return f;
}

SafetensorsFile read_safetensors(const std::filesystem::path& path) {
  return parse_safetensors(read_file_bytes(path), path.string());
}

}  // namespace occwm::convert
