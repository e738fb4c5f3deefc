// The world model graph: hyperparameters, the variant's block kinds, then every layer with the
// widths the hyperparameters imply (the layers' blocks: occwm/block_description.h).
#include <string>

#include "format/model_file/description_reader.h"
#include "format/model_file/internal.h"

namespace occwm::detail {
namespace {

struct Variant {
  const char* name;
  bool hsta, ccsa;
};
constexpr Variant kVariants[] = {
    {"roboocc", true, true},
    {"ccsa-only", false, true},
    {"hsta-only", true, false},
    {"occworld", false, false},
};

// Every middle GroupNorm and the head's LayerNorm use the model's norm_eps.
void same_eps(GraphReader& r, const std::string& where, float eps, const WorldDims& d) {
  if (eps != d.norm_eps) {
    r.fail(where, "eps = " + std::to_string(eps) +
                      " differs from the model's norm_eps = " + std::to_string(d.norm_eps));
  }
}

// The layer's temporal block: the union member the variant has (CCSA or temporal attention).
TemporalBlock read_temporal(GraphReader& r, const fbm::WorldLayer& l, const std::string& where,
                            const WorldDims& d, bool uses_ccsa) {
  TemporalBlock o;
  o.pose_conditioned = uses_ccsa;
  if (uses_ccsa) {
    const fbm::Ccsa* c = l.temporal_as_Ccsa();
    if (c == nullptr) r.fail(where, "temporal block is not the variant's CCSA");
    o.ccsa = desc::read_block<Ccsa>(r, c, where + ".ccsa", d);
  } else {
    const fbm::TemporalAttention* t = l.temporal_as_TemporalAttention();
    if (t == nullptr) r.fail(where, "temporal block is not the variant's temporal attention");
    o.temporal_attn = desc::read_block<TemporalAttention>(r, t, where + ".temporal_attn", d);
  }
  return o;
}

std::vector<WorldLayer> read_layers(
    GraphReader& r, const flatbuffers::Vector<flatbuffers::Offset<fbm::WorldLayer>>* v,
    const std::string& where, const WorldDims& d, bool uses_hsta, bool uses_ccsa) {
  std::vector<WorldLayer> out;
  if (v == nullptr) r.fail(where, "layer list is missing");
  r.in_range(where, "layer count", v->size(), 1, kMaxLayers);
  for (flatbuffers::uoffset_t i = 0; i < v->size(); ++i) {
    const std::string lw = where + "[" + std::to_string(i) + "]";
    const auto& l = r.need(v->Get(i), lw);
    WorldLayer o;
    o.hsta = desc::read_block<Hsta>(r, l.hsta(), lw + (uses_hsta ? ".hsta" : ".spatial"), d.dim,
                                    uses_hsta);
    o.temporal = read_temporal(r, l, lw, d, uses_ccsa);
    out.push_back(std::move(o));
  }
  return out;
}

std::string str(const flatbuffers::String* s) { return s == nullptr ? std::string() : s->str(); }

}  // namespace

WorldModelGraph read_world_model(GraphReader& r, const fbm::WorldModel* p,
                                 const TokenizerGraph& tok, bool aligned) {
  const std::string w = "world_model";
  const auto& m = r.need(p, w);
  WorldModelGraph g;
  g.variant = str(m.variant());
  const Variant* var = nullptr;
  for (const auto& v : kVariants) {
    if (g.variant == v.name) var = &v;
  }
  if (var == nullptr) r.fail(w, "unknown variant \"" + printable(g.variant) + "\"");
  g.uses_hsta = m.uses_hsta();
  g.uses_ccsa = m.uses_ccsa();
  g.uses_pose = m.uses_pose();
  if (g.uses_hsta != var->hsta || g.uses_ccsa != var->ccsa || g.uses_pose != var->ccsa) {
    r.fail(w, "uses_hsta / uses_ccsa / uses_pose disagree with variant \"" + g.variant + "\"");
  }
  g.dim = r.in_range(w, "dim", m.dim(), 1, kMaxChannels);
  if (aligned) {
    // The aligned block embeds the warped history and decodes the cells: no tokens.
    r.expect(w, "codebook_size", m.codebook_size(), 0, "an aligned model has no tokens");
    r.expect(w, "code_dim", m.code_dim(), 0, "an aligned model has no tokens");
    if (m.token_table() >= 0) r.fail(w, "token_table is set in an aligned model");
    if (m.head_proj() != nullptr) r.fail(w, "head_proj is set in an aligned model");
    g.codebook_size = g.code_dim = 0;
  } else {
    g.codebook_size = r.in_range(w, "codebook_size", m.codebook_size(), 1, 65536);
    r.expect(w, "codebook_size", g.codebook_size, tok.codebook_size, "the tokenizer's codebook");
    g.code_dim = r.in_range(w, "code_dim", m.code_dim(), 1, 4096);
    r.expect(w, "code_dim", g.code_dim, tok.code_dim, "the tokenizer's codebook");
  }
  g.pose_dim = r.in_range(w, "pose_dim", m.pose_dim(), 1, 1024);
  g.pose_encoding = str(m.pose_encoding());
  if (g.uses_pose && g.pose_encoding.empty()) r.fail(w, "pose_encoding is missing");
  g.attn_window = r.in_range(w, "attn_window", m.attn_window(), 1, kMaxWindow);
  WorldDims d{};
  d.dim = g.dim;
  d.heads = r.in_range(w, "num_heads", m.num_heads(), 1, kMaxHeads);
  if (g.dim % d.heads != 0) {
    r.fail(w, "dim = " + std::to_string(g.dim) +
                  " is not a multiple of num_heads = " + std::to_string(d.heads));
  }
  d.ffn = r.in_range(w, "ffn_dim", m.ffn_dim(), 1, kMaxChannels);
  d.pose_dim = g.pose_dim;
  d.pose_hidden = r.in_range(w, "pose_hidden", m.pose_hidden(), 1, kMaxChannels);
  r.in_range(w, "6 x dim", std::int64_t{6} * g.dim, 1, kMaxChannels);
  d.window = g.attn_window;
  const std::string bias = str(m.temporal_bias());
  if (bias != "alibi" && bias != "none") {
    r.fail(w, "unknown temporal_bias \"" + printable(bias) + "\"");
  }
  d.alibi = bias == "alibi";
  const int mid_groups = r.in_range(w, "mid_groups", m.mid_groups(), 1, g.dim);
  d.norm_eps = r.eps(w, "norm_eps", m.norm_eps());

  if (!aligned)
    g.token_table = r.tensor(w, "token_table", m.token_table(), {g.codebook_size, g.dim});
  g.encoder = read_layers(r, m.encoder(), w + ".encoder", d, g.uses_hsta, g.uses_ccsa);
  g.middle = read_res_blocks(r, m.middle(), w + ".middle", g.dim);
  for (std::size_t i = 0; i < g.middle.size(); ++i) {
    const std::string bw = w + ".middle[" + std::to_string(i) + "]";
    r.expect(bw + ".norm1", "groups", g.middle[i].norm1.groups, mid_groups, "mid_groups");
    r.expect(bw + ".norm2", "groups", g.middle[i].norm2.groups, mid_groups, "mid_groups");
    same_eps(r, bw + ".norm1", g.middle[i].norm1.eps, d);
    same_eps(r, bw + ".norm2", g.middle[i].norm2.eps, d);
  }
  g.decoder = read_layers(r, m.decoder(), w + ".decoder", d, g.uses_hsta, g.uses_ccsa);
  g.head_norm = read_layer_norm(r, m.head_norm(), w + ".head_norm", g.dim, true);
  if (!aligned)
    g.head_proj = read_linear(r, m.head_proj(), w + ".head_proj", g.dim, g.codebook_size);
  same_eps(r, w + ".head_norm", g.head_norm.eps, d);
  return g;
}

}  // namespace occwm::detail
