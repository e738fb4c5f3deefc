// The world model graph: hyperparameters, the variant's block kinds, then every layer with the
// widths the hyperparameters imply.
#include <cmath>
#include <string>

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

// The hyperparameters every layer is checked against.
struct WorldDims {
  int dim, heads, ffn, pose_dim, pose_hidden, window;
  bool alibi;
  float norm_eps;
};

// Every LayerNorm of the world model and its middle GroupNorms use the model's norm_eps.
void same_eps(GraphReader& r, const std::string& where, float eps, const WorldDims& d) {
  if (eps != d.norm_eps) {
    r.fail(where, "eps = " + std::to_string(eps) +
                      " differs from the model's norm_eps = " + std::to_string(d.norm_eps));
  }
}

CausalConv3d read_causal_conv(GraphReader& r, const fbm::CausalConv3d* b, const std::string& where,
                              int channels, bool spatial) {
  const auto& c = r.need(b, where);
  CausalConv3d o;
  o.in = r.in_range(where, "in_channels", c.in_channels(), 1, kMaxChannels);
  o.out = r.in_range(where, "out_channels", c.out_channels(), 1, kMaxChannels);
  r.expect(where, "in_channels", o.in, channels, "the stream width C");
  r.expect(where, "out_channels", o.out, channels, "the stream width C");
  const auto* k = c.kernel();
  if (k == nullptr || k->size() != 3) r.fail(where, "kernel must have 3 values (kt, kx, ky)");
  o.kernel[0] = r.in_range(where, "kernel kt", k->Get(0), 1, kMaxTemporalKernel);
  o.kernel[1] = r.in_range(where, "kernel kx", k->Get(1), 1, kMaxKernel);
  o.kernel[2] = r.in_range(where, "kernel ky", k->Get(2), 1, kMaxKernel);
  if (o.kernel[1] % 2 == 0 || o.kernel[2] % 2 == 0) r.fail(where, "spatial kernel is not odd");
  if (spatial && o.kernel[0] != 1) {
    r.fail(where, "kernel kt = " + std::to_string(o.kernel[0]) +
                      " in a per-frame spatial block (expected 1)");
  }
  o.weight =
      r.tensor(where, "weight", c.weight(), {o.out, o.in, o.kernel[0], o.kernel[1], o.kernel[2]});
  o.bias = r.tensor(where, "bias", c.bias(), {o.out});
  return o;
}

HstaBranch read_branch(GraphReader& r, const fbm::HstaBranch* b, const std::string& where,
                       int channels, bool spatial) {
  const auto& br = r.need(b, where);
  HstaBranch o;
  const std::string nw = where + ".norm";
  const auto& n = r.need(br.norm(), nw);
  o.norm.channels = r.in_range(nw, "channels", n.channels(), 1, kMaxChannels);
  r.expect(nw, "channels", o.norm.channels, channels, "the stream width C");
  r.eps(nw, "source_eps", n.source_eps());
  o.norm.scale = r.tensor(nw, "scale", n.scale(), {channels});
  o.norm.shift = r.tensor(nw, "shift", n.shift(), {channels});
  o.conv1 = read_causal_conv(r, br.conv1(), where + ".conv1", channels, spatial);
  o.conv2 = read_causal_conv(r, br.conv2(), where + ".conv2", channels, spatial);
  return o;
}

Hsta read_hsta(GraphReader& r, const fbm::Hsta* b, const std::string& where, int channels,
               bool uses_hsta) {
  const auto& h = r.need(b, where);
  Hsta o;
  o.spatial = h.spatial();
  if (o.spatial == uses_hsta) {
    r.fail(where, std::string("spatial = ") + (o.spatial ? "true" : "false") +
                      " disagrees with the variant");
  }
  o.long_branch = read_branch(r, h.long_branch(), where + ".long", channels, o.spatial);
  o.short_branch = read_branch(r, h.short_branch(), where + ".short", channels, o.spatial);
  o.fuse = read_linear(r, h.fuse(), where + ".fuse", 2 * channels, channels);
  return o;
}

Attention read_attention(GraphReader& r, const fbm::Attention* b, const std::string& where,
                         const WorldDims& d) {
  const auto& a = r.need(b, where);
  Attention o;
  o.dim = r.in_range(where, "dim", a.dim(), 1, kMaxChannels);
  r.expect(where, "dim", o.dim, d.dim, "the stream width C");
  o.heads = r.in_range(where, "heads", a.heads(), 1, kMaxHeads);
  r.expect(where, "heads", o.heads, d.heads, "the model's num_heads");
  o.head_dim = r.in_range(where, "head_dim", a.head_dim(), 1, kMaxChannels);
  r.expect(where, "head_dim", o.head_dim, o.dim / o.heads, "dim / heads");
  o.window = r.in_range(where, "window", a.window(), 1, kMaxWindow);
  r.expect(where, "window", o.window, d.window, "the model's attn_window");
  o.q_proj = read_linear(r, a.q_proj(), where + ".q_proj", o.dim, o.dim);
  o.k_proj = read_linear(r, a.k_proj(), where + ".k_proj", o.dim, o.dim);
  o.v_proj = read_linear(r, a.v_proj(), where + ".v_proj", o.dim, o.dim);
  o.out_proj = read_linear(r, a.out_proj(), where + ".out_proj", o.dim, o.dim);
  const TensorView s = r.tensor(where, "alibi_slopes", a.alibi_slopes(), {o.heads});
  o.alibi_slopes.assign(s.data, s.data + o.heads);
  for (float v : o.alibi_slopes) {
    if (!std::isfinite(v) || v < 0.0f || v > 16.0f) {
      r.fail(where, "alibi slope " + std::to_string(v) + " is not in 0..16");
    }
    if (!d.alibi && v != 0.0f) r.fail(where, "temporal_bias is \"none\" but a slope is not 0");
  }
  return o;
}

Ffn read_ffn(GraphReader& r, const fbm::Ffn* b, const std::string& where, const WorldDims& d) {
  const auto& f = r.need(b, where);
  return Ffn{read_linear(r, f.fc1(), where + ".fc1", d.dim, d.ffn),
             read_linear(r, f.fc2(), where + ".fc2", d.ffn, d.dim)};
}

TemporalBlock read_temporal(GraphReader& r, const fbm::WorldLayer& l, const std::string& where,
                            const WorldDims& d, bool uses_ccsa) {
  TemporalBlock o;
  o.pose_conditioned = uses_ccsa;
  if (uses_ccsa) {
    const std::string cw = where + ".ccsa";
    const fbm::Ccsa* c = l.temporal_as_Ccsa();
    if (c == nullptr) r.fail(where, "temporal block is not the variant's CCSA");
    o.ccsa.pose_fc1 = read_linear(r, c->pose_fc1(), cw + ".pose_fc1", d.pose_dim, d.pose_hidden);
    o.ccsa.pose_fc2 = read_linear(r, c->pose_fc2(), cw + ".pose_fc2", d.pose_hidden, d.pose_hidden);
    o.ccsa.modulation =
        read_linear(r, c->modulation(), cw + ".modulation", d.pose_hidden, 6 * d.dim);
    o.ccsa.attn = read_attention(r, c->attn(), cw + ".attn", d);
    o.ccsa.ffn = read_ffn(r, c->ffn(), cw + ".ffn", d);
    o.ccsa.norm_eps = r.eps(cw, "norm_eps", c->norm_eps());
    same_eps(r, cw, o.ccsa.norm_eps, d);
  } else {
    const std::string tw = where + ".temporal_attn";
    const fbm::TemporalAttention* t = l.temporal_as_TemporalAttention();
    if (t == nullptr) r.fail(where, "temporal block is not the variant's temporal attention");
    o.temporal_attn.attn = read_attention(r, t->attn(), tw + ".attn", d);
    o.temporal_attn.ffn = read_ffn(r, t->ffn(), tw + ".ffn", d);
    o.temporal_attn.norm1 = read_layer_norm(r, t->norm1(), tw + ".norm1", d.dim, true);
    o.temporal_attn.norm2 = read_layer_norm(r, t->norm2(), tw + ".norm2", d.dim, true);
    same_eps(r, tw + ".norm1", o.temporal_attn.norm1.eps, d);
    same_eps(r, tw + ".norm2", o.temporal_attn.norm2.eps, d);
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
    o.hsta = read_hsta(r, l.hsta(), lw + (uses_hsta ? ".hsta" : ".spatial"), d.dim, uses_hsta);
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
