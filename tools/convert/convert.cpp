// convert_export: read and check the export, build both graphs (taking every tensor strictly),
// lay out the file (FlatBuffer, 64-byte aligned weights, trailer) and check the result with
// the runtime's loader.
#include "occwm/convert/convert.h"

#include <cstring>
#include <optional>

#include "block_builder.h"
#include "config.h"
#include "export_input.h"
#include "metadata_builder.h"
#include "occwm/error.h"
#include "occwm/model_file.h"

namespace occwm::convert {
namespace {

using nlohmann::json;

std::uint64_t align_up(std::uint64_t n) {
  return (n + kModelAlignment - 1) / kModelAlignment * kModelAlignment;
}

void check_world_summary(const json& doc, const WorldConfig& w, const TokenizerConfig& t) {
  const json& s = doc.at("world_model");
  const std::string where = "model.json: world_model";
  const std::string variant = json_string(s, "variant", where);
  const auto flag = [&](const char* k) {
    const json& v = json_member(s, k, where);
    if (!v.is_boolean()) throw FormatError(where + ": '" + k + "' is not a boolean");
    return v.get<bool>();
  };
  if (variant != w.variant || flag("uses_hsta") != w.uses_hsta ||
      flag("uses_ccsa") != w.uses_ccsa || flag("uses_pose") != w.uses_ccsa) {
    throw FormatError(where + ": variant '" + variant + "' and its flags disagree with config " +
                      "variant '" + w.variant + "'");
  }
  if (w.codebook_size != t.codebook_size || w.code_dim != t.code_dim) {
    throw FormatError("model.json: the world model's codebook shape differs from the tokenizer's");
  }
}

// FlatBuffer, zero padding to a 64-byte boundary, the weight region, the trailer.
std::vector<std::uint8_t> lay_out(flatbuffers::FlatBufferBuilder& fb,
                                  flatbuffers::Offset<fbm::Metadata> meta,
                                  flatbuffers::Offset<fbm::Tokenizer> tok,
                                  flatbuffers::Offset<fbm::WorldModel> world,
                                  flatbuffers::Offset<fbm::GeoHead> geo,
                                  flatbuffers::Offset<fbm::AlignedHead> aligned,
                                  std::uint16_t minor, const std::vector<OutTensor>& outs) {
  std::vector<fbm::Buffer> buffers;
  std::vector<flatbuffers::Offset<fbm::Tensor>> tensors;
  std::uint64_t at = 0;
  for (std::size_t i = 0; i < outs.size(); ++i) {
    const OutTensor& t = outs[i];
    const auto size = static_cast<std::uint64_t>(t.bytes().size());
    buffers.emplace_back(at, size);
    at = align_up(at + size);
    const auto name = fb.CreateString(t.name);
    const auto shape = fb.CreateVector(t.shape);
    flatbuffers::Offset<flatbuffers::Vector<flatbuffers::Offset<flatbuffers::String>>> sources;
    if (!t.sources.empty()) sources = fb.CreateVectorOfStrings(t.sources);
    tensors.push_back(fbm::CreateTensor(fb, name, fbm::DType::F32, shape,
                                        static_cast<std::uint32_t>(i), -1, -1, sources));
  }
  const auto tensors_v = fb.CreateVector(tensors);
  const auto buffers_v = fb.CreateVectorOfStructs(buffers);
  // weights_offset is patched below, once the FlatBuffer's size is known; a non-default
  // placeholder makes sure the field is stored.
  // A file says the oldest minor whose readers run it right (`minor`: 1.0 without a geometry
  // head, 1.1 for a head without history or soft prior, 1.2 with them, 1.3 for an aligned
  // model, 1.4 for one with a residual gate), so that older readers keep loading what they can.
  const auto root = fbm::CreateModel(fb, kModelFormatMajor, minor, meta, tok, world, tensors_v,
                                     buffers_v, /*weights_offset=*/1,
                                     /*weights_size=*/at, geo, aligned);
  fbm::FinishModelBuffer(fb, root);

  const std::uint64_t w = align_up(fb.GetSize());
  std::vector<std::uint8_t> out(static_cast<std::size_t>(w + at), 0);
  std::memcpy(out.data(), fb.GetBufferPointer(), fb.GetSize());
  auto* table = flatbuffers::GetMutableRoot<flatbuffers::Table>(out.data());
  if (!table->SetField<std::uint64_t>(fbm::Model::VT_WEIGHTS_OFFSET, w, 0)) {
    throw FormatError("internal: weights_offset is not stored");
  }
  for (std::size_t i = 0; i < outs.size(); ++i) {
    const auto bytes = outs[i].bytes();
    if (!bytes.empty())
      std::memcpy(out.data() + w + buffers[i].offset(), bytes.data(), bytes.size());
  }
  append_model_trailer(out);
  return out;
}

void check_loads(const std::filesystem::path& export_dir, const std::vector<std::uint8_t>& out) {
  try {
    (void)load_model_from_memory(out);
  } catch (const FormatError& e) {
    throw FormatError(export_dir.string() +
                      ": the converted model does not pass the loader's "
                      "checks: " +
                      e.what());
  }
}

// An aligned model (config.aligned): the world model and the aligned block, no tokenizer,
// format 1.3.
std::vector<std::uint8_t> convert_aligned(const std::filesystem::path& export_dir,
                                          const ExportInput& in, const ConvertOptions& options) {
  const json& cfg = in.doc.at("config");
  const WorldConfig wc = read_world_config(json_member(cfg, "world_model", "model.json: config"),
                                           "model.json: config.world_model");
  const AlignedConfig ac = read_aligned_config(json_member(cfg, "aligned", "model.json: config"),
                                               "model.json: config.aligned");
  const json& s = in.doc.at("world_model");
  const std::string where = "model.json: world_model";
  if (json_string(s, "variant", where) != wc.variant)
    throw FormatError(where + ": variant disagrees with config.world_model's");
  const int unknown = json_int(json_member(in.doc, "unknown", "model.json"), "label",
                               "model.json: unknown", 0, 255);
  TensorPool pool;
  pool.add_part("world_model", *in.world);
  flatbuffers::FlatBufferBuilder fb(1 << 16);
  BlockBuilder wb(fb, pool, "world_model");
  const auto world = build_world_model(wb, wc, {}, true);
  const auto aligned = build_aligned_head(wb, ac, wc.dim, unknown);
  try {
    pool.finish();
  } catch (const FormatError& e) {
    throw FormatError(export_dir.string() + ": " + e.what());
  }
  const auto meta = build_metadata(fb, in.doc, options, wc.attn_window);
  auto out = lay_out(fb, meta, {}, world, {}, aligned, ac.gate_power > 0.0 ? 4 : 3, pool.outputs());
  check_loads(export_dir, out);
  return out;
}

}  // namespace

std::vector<std::uint8_t> convert_export(const std::filesystem::path& export_dir,
                                         const ConvertOptions& options) {
  const ExportInput in = read_export(export_dir);
  const json& cfg = in.doc.at("config");
  if (!in.tokenizer) return convert_aligned(export_dir, in, options);
  const TokenizerConfig tc = read_tokenizer_config(
      json_member(cfg, "tokenizer", "model.json: config"), "model.json: config.tokenizer");
  std::optional<WorldConfig> wc;
  if (in.world) {
    wc = read_world_config(json_member(cfg, "world_model", "model.json: config"),
                           "model.json: config.world_model");
    check_world_summary(in.doc, *wc, tc);
  }

  std::optional<GeoConfig> gc;
  if (in.geo) {
    gc = read_geo_config(json_member(cfg, "geo_head", "model.json: config"),
                         "model.json: config.geo_head");
  }

  TensorPool pool;
  pool.add_part("tokenizer", *in.tokenizer);
  if (in.world) pool.add_part("world_model", *in.world);
  if (in.geo) pool.add_part("geo_head", *in.geo);
  flatbuffers::FlatBufferBuilder fb(1 << 16);
  BlockBuilder tb(fb, pool, "tokenizer");
  std::vector<float> codebook;
  const auto tok = build_tokenizer(tb, tc, codebook);
  flatbuffers::Offset<fbm::WorldModel> world;
  if (wc) {
    BlockBuilder wb(fb, pool, "world_model");
    world = build_world_model(wb, *wc, codebook);
  }
  flatbuffers::Offset<fbm::GeoHead> geo;
  if (gc) {
    BlockBuilder gb(fb, pool, "geo_head");
    geo = build_geo_head(gb, *gc, tc.num_classes);
  }
  try {
    pool.finish();
  } catch (const FormatError& e) {
    throw FormatError(export_dir.string() + ": " + e.what());
  }
  const auto meta = build_metadata(fb, in.doc, options, wc ? wc->attn_window : 0);
  const std::uint16_t minor = !gc ? 0 : gc->uses_format_1_2() ? 2 : 1;
  auto out = lay_out(fb, meta, tok, world, geo, {}, minor, pool.outputs());
  check_loads(export_dir, out);
  return out;
}

}  // namespace occwm::convert
