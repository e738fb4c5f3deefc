// Reading an export directory: model.json's format and version, the safetensors files it names,
// and the agreement of its tensor tables and config with what the files hold.
#include "export_input.h"

#include <string>
#include <vector>

#include "config.h"
#include "occwm/convert/tensor_checks.h"
#include "occwm/error.h"
#include "occwm/file_io.h"

namespace occwm::convert {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

// The safetensors file a part of model.json names: a plain file name inside the directory.
fs::path part_file(const fs::path& dir, const json& part, const std::string& where) {
  const std::string file = json_string(part, "file", where);
  if (file.empty() || file.find('/') != std::string::npos || file == "." || file == "..") {
    throw FormatError(where + ": file '" + file + "' is not a plain file name");
  }
  return dir / file;
}

// model.json's tensor table and the file's header must list the same tensors alike, each
// tensor's bytes must have the sha256 model.json records, and float weights must be finite.
void check_tensor_table(const json& part, const SafetensorsFile& f, const std::string& where) {
  const json& table = json_member(part, "tensors", where);
  if (!table.is_object()) throw FormatError(where + ": 'tensors' is not an object");
  std::vector<std::string> only_json, only_file, differ, bad_hash, non_finite;
  for (const auto& [name, e] : table.items()) {
    const auto it = f.tensors.find(name);
    if (it == f.tensors.end()) {
      only_json.push_back(name);
      continue;
    }
    std::vector<std::int64_t> shape;
    const auto sh = e.find("shape");
    if (sh != e.end() && sh->is_array()) {
      for (const auto& d : *sh) shape.push_back(d.is_number_integer() ? d.get<std::int64_t>() : -1);
    }
    const auto dt = e.find("dtype");
    const bool same_dtype = dt != e.end() && dt->is_string() && *dt == it->second.dtype;
    if (!same_dtype || shape != it->second.shape) {
      differ.push_back(name);
      continue;
    }
    const auto bytes = f.data(it->second);
    const auto h = e.find("sha256");
    const std::string got = sha256_hex(bytes);
    if (h == e.end() || !h->is_string()) {
      bad_hash.push_back(name + " (no sha256 in model.json)");
    } else if (h->get<std::string>() != got) {
      bad_hash.push_back(name + " (model.json " + h->get<std::string>() + ", bytes " + got + ")");
    }
    if (it->second.dtype == "F32") {
      const long i = first_non_finite_f32(bytes);
      if (i >= 0) non_finite.push_back(name + " (element " + std::to_string(i) + ")");
    }
  }
  for (const auto& [name, t] : f.tensors) {
    if (!table.contains(name)) only_file.push_back(name);
  }
  std::string msg;
  if (!only_json.empty()) msg += "; listed in model.json but not in the file: " + join(only_json);
  if (!only_file.empty()) msg += "; in the file but not listed in model.json: " + join(only_file);
  if (!differ.empty()) msg += "; dtype or shape differs from model.json: " + join(differ);
  if (!bad_hash.empty()) msg += "; sha256 differs from model.json: " + join(bad_hash);
  if (!non_finite.empty()) msg += "; non-finite weights (NaN or infinity): " + join(non_finite);
  if (!msg.empty()) throw FormatError(f.name + ": disagrees with model.json" + msg);
}

// The metadata the exporter writes into each safetensors file must match model.json.
void check_file_metadata(const SafetensorsFile& f, const json& doc, const char* part) {
  const auto get = [&](const char* k) {
    const auto it = f.metadata.find(k);
    return it == f.metadata.end() ? std::string() : it->second;
  };
  if (get("part") != part) {
    throw FormatError(f.name + ": metadata part is '" + get("part") + "', expected '" + part + "'");
  }
  const std::string cfg = get("config");
  if (cfg.empty()) return;
  json parsed;
  try {
    parsed = json::parse(cfg);
  } catch (const json::exception&) {
    throw FormatError(f.name + ": metadata config is not JSON");
  }
  if (parsed != doc.at("config")) {
    throw FormatError(f.name + ": was exported with another config than model.json's");
  }
}

}  // namespace

ExportInput read_export(const fs::path& dir) {
  ExportInput in;
  in.dir = dir;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw IoError(dir.string() + ": not an export directory");
  const fs::path mj = dir / "model.json";
  const auto text = read_file_bytes(mj);
  try {
    in.doc = json::parse(text.begin(), text.end());
  } catch (const json::exception& e) {
    throw FormatError(mj.string() + ": not valid JSON (" + e.what() + ")");
  }
  const std::string where = mj.string();
  if (!in.doc.is_object()) throw FormatError(where + ": not a JSON object");
  const std::string format = json_string(in.doc, "format", where);
  if (format != "occwm-model") {
    throw FormatError(where + ": format is '" + format + "', expected 'occwm-model'");
  }
  const int version = json_int(in.doc, "format_version", where, 0, 1 << 20);
  if (version != kExportFormatVersion) {
    throw FormatError(where + ": export format version " + std::to_string(version) +
                      " is not supported (this converter reads version " +
                      std::to_string(kExportFormatVersion) + ")");
  }
  if (!json_member(in.doc, "config", where).is_object()) {
    throw FormatError(where + ": 'config' is not an object");
  }
  const json& tok = json_member(in.doc, "tokenizer", where);
  const bool aligned = in.doc.at("config").contains("aligned");
  if (tok.is_null()) {
    // Only the aligned world model has no tokenizer: it reads labels through its history warp.
    if (!aligned)
      throw FormatError(where + ": 'tokenizer' is null (only an aligned model has none)");
  } else {
    if (aligned) throw FormatError(where + ": an aligned model (config.aligned) has no tokenizer");
    in.tokenizer = read_safetensors(part_file(dir, tok, where + ": tokenizer"));
    check_file_metadata(*in.tokenizer, in.doc, "tokenizer");
    check_tensor_table(tok, *in.tokenizer, where + ": tokenizer");
  }
  const json& world = json_member(in.doc, "world_model", where);
  if (aligned && world.is_null())
    throw FormatError(where + ": an aligned model needs its world_model");
  if (!world.is_null()) {
    in.world = read_safetensors(part_file(dir, world, where + ": world_model"));
    check_file_metadata(*in.world, in.doc, "world_model");
    check_tensor_table(world, *in.world, where + ": world_model");
  }
  if (const auto it = in.doc.find("geo_head"); it != in.doc.end() && !it->is_null()) {
    if (!in.world) throw FormatError(where + ": a geo_head needs a world_model");
    in.geo = read_safetensors(part_file(dir, *it, where + ": geo_head"));
    check_file_metadata(*in.geo, in.doc, "geo_head");
    check_tensor_table(*it, *in.geo, where + ": geo_head");
  }
  return in;
}

}  // namespace occwm::convert
