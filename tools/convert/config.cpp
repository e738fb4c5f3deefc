// Checked reading of model.json's config objects.
#include "config.h"

#include "occwm/block_description.h"
#include "occwm/error.h"
#include "occwm/limits.h"

namespace occwm::convert {
namespace {

using nlohmann::json;

template <std::size_t N>
std::array<int, N> int_list(const json& j, const char* key, const std::string& where, int lo,
                            int hi) {
  const json& v = json_member(j, key, where);
  if (!v.is_array() || v.size() != N) {
    throw FormatError(where + "." + key + " must be a list of " + std::to_string(N) + " integers");
  }
  std::array<int, N> out{};
  for (std::size_t i = 0; i < N; ++i) {
    const json holder = {{"v", v[i]}};
    out[i] = json_int(holder, "v", where + "." + key + "[" + std::to_string(i) + "]", lo, hi);
  }
  return out;
}

}  // namespace

const json& json_member(const json& j, const char* key, const std::string& where) {
  if (!j.is_object()) throw FormatError(where + " is not a JSON object");
  const auto it = j.find(key);
  if (it == j.end()) throw FormatError(where + ": '" + key + "' is missing");
  return *it;
}

const json& json_array(const json& j, const char* key, const std::string& where) {
  const json& v = json_member(j, key, where);
  if (!v.is_array()) throw FormatError(where + ": '" + key + "' is not a list");
  return v;
}

int json_int(const json& j, const char* key, const std::string& where, int lo, int hi) {
  const json& v = json_member(j, key, where);
  if (!v.is_number_integer()) throw FormatError(where + ": '" + key + "' is not an integer");
  const auto x = v.get<std::int64_t>();
  if (x < lo || x > hi) {
    throw FormatError(where + ": '" + key + "' = " + std::to_string(x) + " is outside " +
                      std::to_string(lo) + ".." + std::to_string(hi));
  }
  return static_cast<int>(x);
}

double json_number(const json& j, const char* key, const std::string& where) {
  const json& v = json_member(j, key, where);
  if (!v.is_number()) throw FormatError(where + ": '" + key + "' is not a number");
  return v.get<double>();
}

std::string json_string(const json& j, const char* key, const std::string& where) {
  const json& v = json_member(j, key, where);
  if (!v.is_string()) throw FormatError(where + ": '" + key + "' is not a string");
  return v.get<std::string>();
}

TokenizerConfig read_tokenizer_config(const json& j, const std::string& where) {
  TokenizerConfig c;
  c.grid = int_list<3>(j, "grid", where, 1, 1024);
  c.num_classes = json_int(j, "num_classes", where, 1, 254);
  c.unknown_label = json_int(j, "unknown_label", where, 0, 255);
  c.class_embed_dim = json_int(j, "class_embed_dim", where, 1, 1024);
  c.decoder_voxel_dim = json_int(j, "decoder_voxel_dim", where, 1, 1024);
  c.channels = int_list<2>(j, "channels", where, 1, 1 << 16);
  c.num_res_blocks = json_int(j, "num_res_blocks", where, 0, 64);
  c.num_groups = json_int(j, "num_groups", where, 1, 1 << 16);
  c.codebook_size = json_int(j, "codebook_size", where, 1, 65536);
  c.code_dim = json_int(j, "code_dim", where, 1, 4096);
  return c;
}

WorldConfig read_world_config(const json& j, const std::string& where) {
  WorldConfig c;
  c.variant = json_string(j, "variant", where);
  if (c.variant == "roboocc") {
    c.uses_hsta = c.uses_ccsa = true;
  } else if (c.variant == "ccsa-only") {
    c.uses_ccsa = true;
  } else if (c.variant == "hsta-only") {
    c.uses_hsta = true;
  } else if (c.variant != "occworld") {
    throw FormatError(where + ": unknown variant '" + c.variant + "'");
  }
  c.codebook_size = json_int(j, "codebook_size", where, 1, 65536);
  c.code_dim = json_int(j, "code_dim", where, 1, 4096);
  c.dim = json_int(j, "dim", where, 1, 1 << 16);
  c.enc_layers = json_int(j, "enc_layers", where, 1, 64);
  c.mid_blocks = json_int(j, "mid_blocks", where, 0, 64);
  c.dec_layers = json_int(j, "dec_layers", where, 1, 64);
  c.num_heads = json_int(j, "num_heads", where, 1, 256);
  c.ffn_dim = json_int(j, "ffn_dim", where, 1, 1 << 16);
  c.pose_dim = json_int(j, "pose_dim", where, 1, 1024);
  c.pose_hidden = json_int(j, "pose_hidden", where, 1, 1 << 16);
  c.pose_encoding = json_string(j, "pose_encoding", where);
  c.long_kernel = int_list<3>(j, "long_kernel", where, 1, 64);
  const json& sk = json_member(j, "short_kernels", where);
  if (!sk.is_array() || sk.size() != 2) {
    throw FormatError(where + ": 'short_kernels' must be two kernels");
  }
  for (std::size_t i = 0; i < 2; ++i) {
    const json holder = {{"k", sk[i]}};
    c.short_kernels[i] =
        int_list<3>(holder, "k", where + ".short_kernels[" + std::to_string(i) + "]", 1, 64);
  }
  c.attn_window = json_int(j, "attn_window", where, 1, 4096);
  c.temporal_bias = json_string(j, "temporal_bias", where);
  c.mid_groups = json_int(j, "mid_groups", where, 1, 1 << 16);
  c.norm_eps = json_number(j, "norm_eps", where);
  if (c.dim % c.num_heads != 0) {
    throw FormatError(where + ": dim " + std::to_string(c.dim) +
                      " is not a multiple of num_heads " + std::to_string(c.num_heads));
  }
  return c;
}

AlignedConfig read_aligned_config(const json& j, const std::string& where) {
  // Types and the bounds of what is sized from the config here; every rule across fields
  // (pool divides the grid, empty_scale, prior_eps, gate_power, fusion blocks need the fusion)
  // is the block's description's (occwm/block_description.h), checked when the block is written.
  AlignedConfig c;
  c.grid = int_list<3>(j, "grid", where, 1, desc::kMaxGridDim);
  c.num_classes = json_int(j, "num_classes", where, 2, kMaxClasses);
  c.pool = json_int(j, "pool", where, 1, desc::kMaxPool);
  c.history = json_int(j, "history", where, 1, kMaxHistory);
  c.empty_scale = json_number(j, "empty_scale", where);
  c.prior_eps = json_number(j, "prior_eps", where);
  c.fusion_hidden = json_int(j, "fusion_hidden", where, 0, AlignedGraph::kMaxFusion);
  if (j.contains("prior_known")) {
    const json& k = json_member(j, "prior_known", where);
    if (!k.is_boolean()) throw FormatError(where + ": 'prior_known' is not a boolean");
    c.prior_known = k.get<bool>();
  }
  if (j.contains("fusion_dilations")) {
    const json& d = json_array(j, "fusion_dilations", where);
    for (std::size_t i = 0; i < d.size(); ++i) {
      const json holder = {{"d", d[i]}};
      c.fusion_dilations.push_back(json_int(holder, "d",
                                            where + ".fusion_dilations[" + std::to_string(i) + "]",
                                            1, desc::kMaxDilation));
    }
  }
  if (j.contains("gate_power")) c.gate_power = json_number(j, "gate_power", where);
  return c;
}

GeoConfig read_geo_config(const json& j, const std::string& where) {
  GeoConfig c;
  c.embed_dim = json_int(j, "embed_dim", where, 1, 1024);
  c.hidden = json_int(j, "hidden", where, 1, 1024);
  c.kernel = json_int(j, "kernel", where, 1, 7);
  if (c.kernel % 2 == 0) throw FormatError(where + ": 'kernel' must be odd");
  const std::string block = json_string(j, "block", where);
  if (block != "separable") {
    throw FormatError(where + ": block '" + block +
                      "' is not supported by the runtime (it runs 'separable' heads)");
  }
  const json& tk = json_member(j, "token_input", where);
  if (!tk.is_boolean()) throw FormatError(where + ": 'token_input' is not a boolean");
  c.token_input = tk.get<bool>();
  const json& d = json_array(j, "dilations", where);
  if (d.size() > 16) throw FormatError(where + ": more than 16 dilations");
  for (std::size_t i = 0; i < d.size(); ++i) {
    const json holder = {{"d", d[i]}};
    c.dilations.push_back(
        json_int(holder, "d", where + ".dilations[" + std::to_string(i) + "]", 1, 8));
  }
  // Format 1.2 fields; an export written before them has none and means format 1.1's head.
  if (j.contains("history")) c.history = json_int(j, "history", where, 1, kMaxHistory);
  if (j.contains("prior")) {
    const std::string prior = json_string(j, "prior", where);
    if (prior != "nearest" && prior != "soft")
      throw FormatError(where + ": prior '" + prior + "' is not 'nearest' or 'soft'");
    c.soft_prior = prior == "soft";
  }
  if (j.contains("empty_scale")) {
    c.empty_scale = json_number(j, "empty_scale", where);
    if (!(c.empty_scale > 0.0 && c.empty_scale <= 1.0))
      throw FormatError(where + ": 'empty_scale' must be in (0, 1]");
    if (!c.soft_prior && c.empty_scale != 1.0)
      throw FormatError(where + ": 'empty_scale' applies to the soft prior only");
  }
  if (j.contains("head_region")) {
    const std::string region = json_string(j, "head_region", where);
    if (region != "all" && region != "unknown")
      throw FormatError(where + ": head_region '" + region + "' is not 'all' or 'unknown'");
    c.head_unknown_only = region == "unknown";
  }
  if (j.contains("rollout_feedback")) {
    const json& f = json_member(j, "rollout_feedback", where);
    if (!f.is_boolean()) throw FormatError(where + ": 'rollout_feedback' is not a boolean");
    c.rollout_feedback = f.get<bool>();
  }
  if (c.rollout_feedback && c.history != 1)
    throw FormatError(where + ": 'rollout_feedback' needs 'history' 1");
  return c;
}

}  // namespace occwm::convert
