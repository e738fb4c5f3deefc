// Metadata: names, licence, provenance, grid, classes, pose encoding.
#include "metadata_builder.h"

#include <vector>

#include "config.h"
#include "occwm/error.h"

namespace occwm::convert {
namespace {

namespace fbm = occwm::fbs::model;
using nlohmann::json;

std::string string_or(const json& j, const char* key, const std::string& fallback) {
  const auto it = j.find(key);
  if (it == j.end() || it->is_null()) return fallback;
  if (!it->is_string()) throw FormatError(std::string("provenance: '") + key + "' is not a string");
  return it->get<std::string>();
}

std::uint64_t steps(const json& p, const char* key, const char* alt) {
  for (const char* k : {key, alt}) {
    const auto it = p.find(k);
    if (it == p.end() || it->is_null()) continue;
    if (!it->is_number_integer() || it->get<std::int64_t>() < 0) {
      throw FormatError(std::string("provenance: '") + k + "' is not a step count");
    }
    return it->get<std::uint64_t>();
  }
  return 0;
}

flatbuffers::Offset<fbm::Provenance> build_provenance(flatbuffers::FlatBufferBuilder& fb,
                                                      const json& p) {
  std::vector<flatbuffers::Offset<fbm::Metric>> metrics;
  if (const auto it = p.find("metrics"); it != p.end() && !it->is_null()) {
    if (!it->is_object()) throw FormatError("provenance: 'metrics' is not an object");
    for (const auto& [k, v] : it->items()) {  // sorted by name
      if (!v.is_number()) throw FormatError("provenance: metric '" + k + "' is not a number");
      const auto name = fb.CreateString(k);
      metrics.push_back(fbm::CreateMetric(fb, name, v.get<double>()));
    }
  }
  const auto dataset = fb.CreateString(string_or(p, "dataset", ""));
  const auto split = fb.CreateString(string_or(p, "split", ""));
  const auto command = fb.CreateString(string_or(p, "command", ""));
  const auto metrics_v = fb.CreateVector(metrics);
  const auto text = fb.CreateString(p.dump());
  return fbm::CreateProvenance(fb, dataset, split, steps(p, "tokenizer_steps", "tokenizer_step"),
                               steps(p, "world_model_steps", "world_step"), command, metrics_v,
                               text);
}

}  // namespace

json merged_provenance(const json& doc, const ConvertOptions& options) {
  json p = json::object();
  if (const auto it = doc.find("provenance"); it != doc.end() && !it->is_null()) {
    if (!it->is_object()) throw FormatError("model.json: 'provenance' is not an object");
    p = *it;
  }
  if (!options.provenance_json.empty()) {
    json extra;
    try {
      extra = json::parse(options.provenance_json);
    } catch (const json::exception& e) {
      throw FormatError(std::string("provenance: not valid JSON (") + e.what() + ")");
    }
    if (!extra.is_object()) throw FormatError("provenance: not a JSON object");
    p.update(extra);
  }
  return p;
}

flatbuffers::Offset<fbm::Metadata> build_metadata(flatbuffers::FlatBufferBuilder& fb,
                                                  const json& doc, const ConvertOptions& options,
                                                  int max_history) {
  const std::string w = "model.json";
  const std::string preset = json_string(doc, "preset", w);
  const json& world = doc.at("world_model");
  // An aligned export's own variant (roboocc-aligned) names it better than its world model's
  // layers (roboocc).
  const bool aligned = doc.contains("config") && doc.at("config").contains("aligned");
  const std::string variant = aligned && doc.contains("variant") ? json_string(doc, "variant", w)
                              : world.is_null()
                                  ? ""
                                  : json_string(world, "variant", w + ": world_model");
  std::string name = options.name;
  if (name.empty()) name = preset + "-" + (variant.empty() ? "tokenizer" : variant);
  std::string description = options.description;
  if (description.empty()) {
    description = "RoboOccWorld, " + preset + " preset, " +
                  (variant.empty() ? "tokenizer only" : variant + " world model");
  }
  const std::string licence = options.licence.empty() ? "unspecified" : options.licence;

  const auto provenance = build_provenance(fb, merged_provenance(doc, options));

  const json& grid = json_member(doc, "grid", w);
  const json& dims = json_member(grid, "dims", w + ": grid");
  if (!dims.is_array() || dims.size() != 3) throw FormatError(w + ": grid.dims needs 3 values");
  std::vector<int> dv;
  for (const auto& d : dims) {
    if (!d.is_number_integer()) throw FormatError(w + ": grid.dims are not integers");
    dv.push_back(d.get<int>());
  }
  const auto dims_v = fb.CreateVector(dv);
  const auto axes = fb.CreateString(string_or(grid, "axes", ""));
  const auto grid_o = fbm::CreateGridSpec(
      fb, dims_v, static_cast<float>(json_number(grid, "voxel_size", w + ": grid")), axes);

  std::vector<flatbuffers::Offset<fbm::ClassInfo>> classes;
  const json& cl = json_member(doc, "classes", w);
  if (!cl.is_array()) throw FormatError(w + ": 'classes' is not a list");
  for (std::size_t i = 0; i < cl.size(); ++i) {
    const std::string cw = w + ": classes[" + std::to_string(i) + "]";
    const int id = json_int(cl[i], "id", cw, 0, 255);
    const auto cname = fb.CreateString(json_string(cl[i], "name", cw));
    const json& rgb = json_member(cl[i], "rgb", cw);
    std::vector<std::uint8_t> rv;
    if (!rgb.is_array() || rgb.size() != 3) throw FormatError(cw + ": rgb needs 3 values");
    for (std::size_t k = 0; k < 3; ++k) {
      const json holder = {{"c", rgb[k]}};
      rv.push_back(static_cast<std::uint8_t>(json_int(holder, "c", cw + ".rgb", 0, 255)));
    }
    const auto rgb_v = fb.CreateVector(rv);
    classes.push_back(fbm::CreateClassInfo(fb, static_cast<std::uint8_t>(id), cname, rgb_v));
  }
  const auto classes_v = fb.CreateVector(classes);
  const int unknown = json_int(json_member(doc, "unknown", w), "label", w + ": unknown", 0, 255);

  const json& pe = json_member(doc, "pose_encoding", w);
  const std::string pw = w + ": pose_encoding";
  const auto pe_name = fb.CreateString(json_string(pe, "name", pw));
  std::vector<flatbuffers::Offset<flatbuffers::String>> fields;
  for (const auto& f : json_array(pe, "fields", pw)) {
    if (!f.is_string()) throw FormatError(pw + ": fields are not strings");
    fields.push_back(fb.CreateString(f.get<std::string>()));
  }
  const auto fields_v = fb.CreateVector(fields);
  std::vector<float> identity;
  for (const auto& x : json_array(pe, "identity", pw)) {
    if (!x.is_number()) throw FormatError(pw + ": identity is not a list of numbers");
    identity.push_back(x.get<float>());
  }
  const auto identity_v = fb.CreateVector(identity);
  const auto definition = fb.CreateString(string_or(pe, "definition", ""));
  const auto used = json_member(pe, "used_by_world_model", pw);
  const auto pe_o =
      fbm::CreatePoseEncoding(fb, pe_name, json_int(pe, "dim", pw, 0, 1024), fields_v, identity_v,
                              definition, used.is_boolean() && used.get<bool>());

  const auto name_s = fb.CreateString(name);
  const auto description_s = fb.CreateString(description);
  const auto licence_s = fb.CreateString(licence);
  const auto preset_s = fb.CreateString(preset);
  const auto converter = fb.CreateString(std::string("occwm convert ") + OCCWM_VERSION);
  return fbm::CreateMetadata(fb, name_s, description_s, licence_s, preset_s, provenance, grid_o,
                             classes_v, unknown, pe_o, max_history, converter,
                             json_int(doc, "format_version", w, 0, 1 << 20));
}

}  // namespace occwm::convert
