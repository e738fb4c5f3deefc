// occwm inspect: metadata, blocks, tensor table, sizes, parameter count and checksum of a .occwm
// model file. The file goes through the full loader first: a refused file is an error.
#include <cinttypes>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "commands.h"
#include "inspect_graph.h"
#include "inspect_snapshot.h"
#include "occwm/model_file.h"

namespace occwm::cli {
namespace {

using nlohmann::json;

struct Block {
  std::string name, type;
  json params;
};

std::string hex(std::uint64_t v) {
  char s[17];
  std::snprintf(s, sizeof s, "%016" PRIx64, v);
  return s;
}

// A float as the short decimal it was written from (1e-06, not 9.99999997e-07).
double num(float f) {
  char s[32];
  std::snprintf(s, sizeof s, "%.7g", static_cast<double>(f));
  return std::strtod(s, nullptr);
}

json conv2d(const Conv2d& c) {
  return {{"in", c.in}, {"out", c.out}, {"kernel", c.kernel}, {"stride", c.stride}, {"pad", c.pad}};
}
json linear(const Linear& l) { return {{"in", l.in}, {"out", l.out}}; }
json group_norm(const GroupNorm& g) {
  return {{"channels", g.channels}, {"groups", g.groups}, {"eps", num(g.eps)}};
}

void res_blocks(std::vector<Block>& out, const std::string& name,
                const std::vector<ResBlock2d>& blocks) {
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    const auto& b = blocks[i];
    out.push_back({name + "[" + std::to_string(i) + "]",
                   "ResBlock2d",
                   {{"channels", b.conv1.out},
                    {"kernel", b.conv1.kernel},
                    {"groups", b.norm1.groups},
                    {"eps", num(b.norm1.eps)}}});
  }
}

json causal(const CausalConv3d& c) { return c.kernel; }

void world_layers(std::vector<Block>& out, const std::string& name,
                  const std::vector<WorldLayer>& layers, bool temporal_first) {
  for (std::size_t i = 0; i < layers.size(); ++i) {
    const auto& l = layers[i];
    const std::string p = name + "[" + std::to_string(i) + "]";
    const Hsta& h = l.hsta;
    Block spatio{p + (h.spatial ? ".spatial" : ".hsta"),
                 h.spatial ? "Spatial" : "HSTA",
                 {{"channels", h.fuse.out},
                  {"long_kernels", {causal(h.long_branch.conv1), causal(h.long_branch.conv2)}},
                  {"short_kernels", {causal(h.short_branch.conv1), causal(h.short_branch.conv2)}}}};
    const TemporalBlock& t = l.temporal;
    const Attention& a = t.pose_conditioned ? t.ccsa.attn : t.temporal_attn.attn;
    const Ffn& f = t.pose_conditioned ? t.ccsa.ffn : t.temporal_attn.ffn;
    Block temporal{p + (t.pose_conditioned ? ".ccsa" : ".temporal_attn"),
                   t.pose_conditioned ? "CCSA" : "TemporalAttention",
                   {{"dim", a.dim},
                    {"heads", a.heads},
                    {"head_dim", a.head_dim},
                    {"window", a.window},
                    {"ffn", f.fc1.out},
                    {"alibi_slopes", a.alibi_slopes}}};
    if (t.pose_conditioned) {
      temporal.params["pose"] = {t.ccsa.pose_fc1.in, t.ccsa.pose_fc1.out};
      temporal.params["norm_eps"] = num(t.ccsa.norm_eps);
    }
    if (temporal_first) {
      out.push_back(std::move(temporal));
      out.push_back(std::move(spatio));
    } else {
      out.push_back(std::move(spatio));
      out.push_back(std::move(temporal));
    }
  }
}

// The roboocc-aligned model: its input (the history warp, the embed) and its voxel head.
void aligned_blocks(std::vector<Block>& out, const ModelGraph& g) {
  const AlignedGraph& a = g.aligned;
  const WorldModelGraph& w = g.world;
  const std::string ap = "aligned.";
  out.push_back({ap + "warp",
                 "AlignedWarp",
                 {{"classes", a.num_classes},
                  {"codes", a.num_classes + 2},
                  {"history", a.history},
                  {"pool", a.pool},
                  {"features", "vote and newest frame code histograms, pooled"}}});
  out.push_back({ap + "embed", "Linear", linear(a.embed)});
  world_layers(out, "world_model.encoder", w.encoder, false);
  res_blocks(out, "world_model.middle", w.middle);
  world_layers(out, "world_model.decoder", w.decoder, true);
  out.push_back({"world_model.head_norm",
                 "LayerNorm",
                 {{"channels", w.head_norm.channels}, {"eps", num(w.head_norm.eps)}}});
  out.push_back({ap + "unpool", "Linear", linear(a.unpool)});
  out.push_back({ap + "prior",
                 "AlignedPrior",
                 {{"empty_scale", num(a.empty_scale)},
                  {"eps", num(a.prior_eps)},
                  {"over_known_mass", a.prior_known},
                  {"prior_scale", num(a.prior_scale)}}});
  if (a.has_fusion) {
    out.push_back({ap + "fusion_in", "Linear", linear(a.fusion_in)});
    for (std::size_t i = 0; i < a.fusion_blocks.size(); ++i) {
      const auto& b = a.fusion_blocks[i];
      out.push_back({ap + "fusion_blocks[" + std::to_string(i) + "]",
                     "GeoBlock",
                     {{"channels", b.depthwise.channels},
                      {"kernel", b.depthwise.kernel},
                      {"dilation", b.depthwise.dilation}}});
    }
    out.push_back({ap + "fusion_out", "Linear", linear(a.fusion_out)});
  }
  if (a.gate_power > 0.0f)
    out.push_back({ap + "gate",
                   "AlignedGate",
                   {{"power", num(a.gate_power)},
                    {"rule", "prior_scale p + (1 - m)^power residual, m the known mass"}}});
}

std::vector<Block> blocks_of(const ModelGraph& g) {
  std::vector<Block> out;
  if (g.has_aligned) {
    aligned_blocks(out, g);
    return out;
  }
  const TokenizerGraph& t = g.tokenizer;
  const std::string tp = "tokenizer.";
  out.push_back({tp + "class_embed",
                 "Embedding",
                 {{"rows", t.num_classes + 1},
                  {"dim", t.class_embed_dim},
                  {"unknown_label", t.unknown_label}}});
  out.push_back({tp + "enc_conv_in", "Conv2d", conv2d(t.enc_conv_in)});
  res_blocks(out, tp + "enc_res_full", t.enc_res_full);
  out.push_back({tp + "enc_down", "Conv2d", conv2d(t.enc_down)});
  res_blocks(out, tp + "enc_res_half", t.enc_res_half);
  out.push_back({tp + "enc_norm_out", "GroupNorm", group_norm(t.enc_norm_out)});
  out.push_back({tp + "enc_conv_out", "Conv2d", conv2d(t.enc_conv_out)});
  out.push_back({tp + "codebook", "Codebook", {{"codes", t.codebook_size}, {"dim", t.code_dim}}});
  out.push_back({tp + "dec_conv_in", "Conv2d", conv2d(t.dec_conv_in)});
  res_blocks(out, tp + "dec_res_half", t.dec_res_half);
  out.push_back({tp + "dec_up", "Conv2d", conv2d(t.dec_up)});
  res_blocks(out, tp + "dec_res_full", t.dec_res_full);
  out.push_back({tp + "dec_norm_out", "GroupNorm", group_norm(t.dec_norm_out)});
  out.push_back({tp + "dec_conv_out", "Conv2d", conv2d(t.dec_conv_out)});
  out.push_back({tp + "classifier", "Linear", linear(t.classifier)});
  if (!g.has_world_model) return out;
  const WorldModelGraph& w = g.world;
  const std::string wp = "world_model.";
  out.push_back({wp + "input_embed", "TokenTable", {{"codes", w.codebook_size}, {"dim", w.dim}}});
  world_layers(out, wp + "encoder", w.encoder, false);
  res_blocks(out, wp + "middle", w.middle);
  world_layers(out, wp + "decoder", w.decoder, true);
  out.push_back({wp + "head_norm",
                 "LayerNorm",
                 {{"channels", w.head_norm.channels}, {"eps", num(w.head_norm.eps)}}});
  out.push_back({wp + "head_proj", "Linear", linear(w.head_proj)});
  if (!g.has_geo_head) return out;
  const GeoHeadGraph& h = g.geo;
  const std::string gp = "geo_head.";
  out.push_back(
      {gp + "warp",
       "GeoWarp",
       {{"codes", GeoHeadGraph::kNumCodes},
        {"features", h.history > 1 ? "nearest code, trilinear code histogram averaged over the "
                                     "history, sub-voxel offset"
                                   : "nearest code, trilinear code histogram, sub-voxel offset"},
        {"history", h.history},
        {"source", h.rollout_feedback
                       ? "the last frame (a rollout: its last forecast)"
                       : "the observed history (a rollout: the same, at every pose)"},
        {"prior", h.prior == GeoHeadGraph::Prior::kSoft ? "soft" : "nearest"},
        {"empty_scale", num(h.empty_scale)},
        {"head_region", h.head_unknown_only ? "unknown" : "all"}}});
  out.push_back({gp + "proj_in",
                 "GeoEmbed",
                 {{"in", h.proj_in.in},
                  {"out", h.proj_in.out},
                  {"embed_dim", h.embed_dim},
                  {"token_input", h.token_input}}});
  for (std::size_t i = 0; i < h.blocks.size(); ++i) {
    const auto& b = h.blocks[i];
    out.push_back({gp + "blocks[" + std::to_string(i) + "]",
                   "GeoBlock",
                   {{"channels", b.depthwise.channels},
                    {"kernel", b.depthwise.kernel},
                    {"dilation", b.depthwise.dilation}}});
  }
  out.push_back(
      {gp + "proj_out",
       "Linear",
       {{"in", h.proj_out.in}, {"out", h.proj_out.out}, {"prior_scale", num(h.prior_scale)}}});
  return out;
}

json describe(const std::string& path, const ModelFile& f) {
  const ModelInfo& i = f.graph.info;
  const ModelFileMetadata& m = f.metadata;
  json j;
  j["file"] = path;
  j["format_version"] = std::to_string(i.format_major) + "." + std::to_string(i.format_minor);
  j["name"] = i.name;
  j["description"] = i.description;
  j["licence"] = i.licence;
  j["preset"] = i.preset;
  j["converter"] = m.converter;
  j["export_format_version"] = m.export_format_version;
  json prov = i.provenance_json;
  if (auto parsed = json::parse(i.provenance_json, nullptr, false); !parsed.is_discarded())
    prov = parsed;
  j["provenance"] = prov;
  j["grid"] = {{"dims", i.grid}, {"voxel_size", num(i.voxel_size)}, {"axes", m.grid_axes}};
  j["classes"] = json::array();
  for (const auto& c : i.classes)
    j["classes"].push_back({{"id", c.id}, {"name", c.name}, {"rgb", c.rgb}});
  j["unknown_label"] = m.unknown_label;
  j["pose_encoding"] = {{"name", m.pose_name},
                        {"dim", m.pose_dim},
                        {"used_by_world_model", m.pose_used},
                        {"fields", m.pose_fields},
                        {"identity", m.pose_identity},
                        {"definition", m.pose_definition}};
  j["max_history"] = m.max_history;
  j["world_model"] = f.graph.has_world_model ? json(f.graph.world.variant) : json(nullptr);
  j["variant"] = !f.graph.has_world_model ? json(nullptr)
                 : f.graph.has_geo_head   ? json(f.graph.world.variant + "-geo")
                 : f.graph.has_aligned    ? json(f.graph.world.variant + "-aligned")
                                          : json(f.graph.world.variant);
  j["blocks"] = json::array();
  for (const auto& b : blocks_of(f.graph)) {
    j["blocks"].push_back({{"name", b.name}, {"type", b.type}, {"params", b.params}});
  }
  std::int64_t total = 0, tok = 0;
  std::uint64_t tok_bytes = 0, all_bytes = 0;
  j["tensors"] = json::array();
  for (const auto& t : f.layout.tensors) {
    std::int64_t n = 1;
    for (auto d : t.shape) n *= d;
    total += n;
    all_bytes += t.size;
    if (t.name.rfind("tokenizer.", 0) == 0) {
      tok += n;
      tok_bytes += t.size;
    }
    json e = {{"name", t.name},
              {"dtype", t.dtype},
              {"shape", t.shape},
              {"offset", t.offset},
              {"bytes", t.size}};
    if (!t.sources.empty()) e["sources"] = t.sources;
    j["tensors"].push_back(std::move(e));
  }
  const ModelFileLayout& l = f.layout;
  j["sizes"] = {{"file", l.file_size},
                {"flatbuffer", l.flatbuffer_size},
                {"weights_offset", l.weights_offset},
                {"weights", l.weights_size},
                {"tokenizer_tensor_bytes", tok_bytes},
                {"world_model_tensor_bytes", all_bytes - tok_bytes}};
  j["parameters"] = {{"total", total}, {"tokenizer", tok}, {"world_model", total - tok}};
  j["checksum"] = hex(i.checksum);
  return j;
}

std::string compact(const json& v) { return v.dump(); }

void print_text(const json& j, bool summary) {
  std::printf("%s: occwm model file, format %s\n", j["file"].get<std::string>().c_str(),
              j["format_version"].get<std::string>().c_str());
  for (const char* k : {"name", "description", "licence", "preset", "converter"}) {
    std::printf("  %-13s %s\n", k, j[k].get<std::string>().c_str());
  }
  std::printf("  %-13s %s\n", "provenance", compact(j["provenance"]).c_str());
  const auto& g = j["grid"];
  std::printf("  %-13s %s, voxel %.3f m (%s)\n", "grid", compact(g["dims"]).c_str(),
              g["voxel_size"].get<double>(), g["axes"].get<std::string>().c_str());
  std::printf("  %-13s", "classes");
  for (const auto& c : j["classes"]) {
    const auto& rgb = c["rgb"];
    std::printf(" %d:%s #%02x%02x%02x", c["id"].get<int>(), c["name"].get<std::string>().c_str(),
                rgb[0].get<unsigned>(), rgb[1].get<unsigned>(), rgb[2].get<unsigned>());
  }
  std::printf("\n  %-13s %d (input only)\n", "unknown", j["unknown_label"].get<int>());
  const auto& pe = j["pose_encoding"];
  std::printf("  %-13s %s (%d numbers)%s\n", "pose", pe["name"].get<std::string>().c_str(),
              pe["dim"].get<int>(), pe["used_by_world_model"].get<bool>() ? "" : ", unused");
  std::printf("  %-13s %d frames\n", "max history", j["max_history"].get<int>());
  std::printf("  %-13s %s\n", "world model",
              j["world_model"].is_null() ? "none" : j["world_model"].get<std::string>().c_str());
  std::printf("  %-13s %s\n", "variant",
              j["variant"].is_null() ? "tokenizer only" : j["variant"].get<std::string>().c_str());

  if (summary) {
    std::printf("  %-13s %zu blocks, %zu tensors, %" PRId64 " parameters, %" PRIu64 " bytes\n",
                "contents", j["blocks"].size(), j["tensors"].size(),
                j["parameters"]["total"].get<std::int64_t>(),
                j["sizes"]["file"].get<std::uint64_t>());
    std::printf("  %-13s %s (verified)\n", "checksum", j["checksum"].get<std::string>().c_str());
    return;
  }
  std::printf("\nblocks (%zu)\n", j["blocks"].size());
  for (const auto& b : j["blocks"]) {
    std::printf("  %-40s %-18s %s\n", b["name"].get<std::string>().c_str(),
                b["type"].get<std::string>().c_str(), compact(b["params"]).c_str());
  }
  std::printf("\ntensors (%zu)\n", j["tensors"].size());
  std::printf("  %-58s %-5s %-20s %10s %10s\n", "name", "dtype", "shape", "offset", "bytes");
  for (const auto& t : j["tensors"]) {
    std::string line = t["name"].get<std::string>();
    std::printf("  %-58s %-5s %-20s %10" PRIu64 " %10" PRIu64 "%s%s\n", line.c_str(),
                t["dtype"].get<std::string>().c_str(), compact(t["shape"]).c_str(),
                t["offset"].get<std::uint64_t>(), t["bytes"].get<std::uint64_t>(),
                t.contains("sources") ? "  computed from " : "",
                t.contains("sources") ? compact(t["sources"]).c_str() : "");
  }
  const auto& s = j["sizes"];
  const auto& p = j["parameters"];
  std::printf("\nsizes: file %" PRIu64 " bytes, FlatBuffer %" PRIu64 ", weights %" PRIu64
              " at offset %" PRIu64 "\n",
              s["file"].get<std::uint64_t>(), s["flatbuffer"].get<std::uint64_t>(),
              s["weights"].get<std::uint64_t>(), s["weights_offset"].get<std::uint64_t>());
  std::printf("parameters: %" PRId64 " (tokenizer %" PRId64 ", world model %" PRId64 ")\n",
              p["total"].get<std::int64_t>(), p["tokenizer"].get<std::int64_t>(),
              p["world_model"].get<std::int64_t>());
  std::printf("checksum: %s (verified)\n", j["checksum"].get<std::string>().c_str());
}

struct InspectArgs {
  std::string file;
  bool json = false;
  bool summary = false;
  bool graph = false;
};

}  // namespace

void register_inspect(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "inspect",
      "Verify a .occwm model file and print its metadata, blocks and tensors (or a .occsnap "
      "session snapshot's description)");
  auto a = std::make_shared<InspectArgs>();
  cmd->add_option("file", a->file, "Model file (.occwm) or session snapshot (.occsnap)")
      ->required();
  cmd->add_flag("--json", a->json, "Print one JSON object");
  cmd->add_flag("--summary", a->summary,
                "Text: only the metadata and totals (no block and tensor lists)");
  cmd->add_flag("--graph", a->graph,
                "Print the loaded graph as one JSON object: every block's schema fields, tensors "
                "and child blocks (through the blocks' descriptions)");
  cmd->callback([a] {
    if (is_snapshot_file(a->file)) {
      inspect_snapshot(a->file, a->json);
      return;
    }
    const ModelFile f = open_model_file(a->file);
    if (a->graph) {
      std::printf("%s\n", graph_json(f.graph).dump(2).c_str());
      return;
    }
    const json j = describe(a->file, f);
    if (a->json) {
      std::printf("%s\n", j.dump(2).c_str());
    } else {
      print_text(j, a->summary);
    }
  });
}

}  // namespace occwm::cli
