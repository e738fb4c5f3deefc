// The graph walked through the blocks' descriptions (inspect_graph.h). The top-level parts
// (tokenizer, world model, geometry head), which are not described, are listed here by hand.
#include "inspect_graph.h"

#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "occwm/block_description.h"

namespace occwm::cli {
namespace {

using nlohmann::ordered_json;

// A float as the short decimal it was written from (1e-06, not 9.99999997e-07).
double num(float f) {
  char s[32];
  std::snprintf(s, sizeof s, "%.7g", static_cast<double>(f));
  return std::strtod(s, nullptr);
}

ordered_json tensor_json(const TensorView& t) { return {{"tensor", t.name}, {"shape", t.shape}}; }

// Records each field of a description as it is visited; checks and expectations are the
// loader's and the converter's business and record nothing.
class JsonVisitor {
 public:
  ordered_json j = ordered_json::object();

  template <auto G, auto A>
  void integer(desc::Field<G, A> f, int& x, std::int64_t, std::int64_t) {
    j[f.name] = x;
  }
  template <auto G, auto A>
  void width(desc::Field<G, A> f, int& x, int, const char*) {
    j[f.name] = x;
  }
  template <auto G, auto A>
  void expect(desc::Field<G, A>, int, int, const char*) {}
  template <auto G, auto A>
  void real(desc::Field<G, A> f, float& x) {
    j[f.name] = num(x);
  }
  template <auto G, auto A>
  void eps(desc::Field<G, A> f, float& x) {
    j[f.name] = num(x);
  }
  template <auto G, auto A>
  void flag(desc::Field<G, A> f, bool& x) {
    j[f.name] = x;
  }
  template <auto G, auto A, std::size_t N>
  void ints(desc::Field<G, A> f, std::array<int, N>& x, std::int64_t, std::int64_t) {
    j[f.name] = x;
  }
  template <auto G, auto A>
  void tensor(desc::Field<G, A> f, TensorView& x, const std::vector<std::int64_t>&, const char*) {
    j[f.name] = tensor_json(x);
  }
  template <auto G, auto A>
  void values(desc::Field<G, A> f, std::vector<float>& x, const std::vector<std::int64_t>&,
              const char*) {
    ordered_json v = ordered_json::array();
    for (float e : x) v.push_back(num(e));
    j[f.name] = v;
  }
  template <auto G, auto A>
  void scalar(desc::Field<G, A> f, float& x, const char*) {
    j[f.name] = num(x);
  }
  template <auto G, auto A>
  bool no_tensor(desc::Field<G, A>) {
    return true;
  }
  template <auto G, auto A>
  bool present(desc::Field<G, A>, bool& x) {
    return x;
  }
  template <auto G, auto A, typename Block, typename... Ctx>
  void child(desc::Field<G, A> f, Block& x, const std::string&, Ctx&&... ctx) {
    JsonVisitor v;
    describe(v, x, std::forward<Ctx>(ctx)...);
    j[f.name] = std::move(v.j);
  }
  template <auto G, auto A, typename Block, typename Fn>
  void children(desc::Field<G, A> f, std::vector<Block>& xs, std::int64_t, std::int64_t, Fn&& fn) {
    if (xs.empty()) return;
    ordered_json a = ordered_json::array();
    for (std::size_t i = 0; i < xs.size(); ++i) {
      JsonVisitor v;
      fn(v, xs[i], static_cast<int>(i));
      a.push_back(std::move(v.j));
    }
    j[f.name] = std::move(a);
  }
  void check(bool, const std::string&) const {}
};

// `block` (a copy: descriptions may set derived members) through its description.
template <typename Block, typename... Ctx>
ordered_json described(Block block, Ctx&&... ctx) {
  JsonVisitor v;
  describe(v, block, std::forward<Ctx>(ctx)...);
  return std::move(v.j);
}

template <typename Block, typename... Ctx>
ordered_json list(const std::vector<Block>& blocks, Ctx&&... ctx) {
  ordered_json a = ordered_json::array();
  for (const Block& b : blocks) a.push_back(described(b, ctx...));
  return a;
}

ordered_json tokenizer_json(const TokenizerGraph& t) {
  ordered_json j;
  j["grid"] = t.grid;
  j["num_classes"] = t.num_classes;
  j["unknown_label"] = t.unknown_label;
  j["class_embed"] = tensor_json(t.class_embed);
  j["enc_conv_in"] = described(t.enc_conv_in, -1, -1, -1);
  j["enc_res_full"] = list(t.enc_res_full, -1);
  j["enc_down"] = described(t.enc_down, -1, -1, -1);
  j["enc_res_half"] = list(t.enc_res_half, -1);
  j["enc_norm_out"] = described(t.enc_norm_out, -1);
  j["enc_conv_out"] = described(t.enc_conv_out, -1, -1, -1);
  j["codebook"] = tensor_json(t.codebook);
  j["code_norms"] = tensor_json(t.code_norms);
  j["dec_conv_in"] = described(t.dec_conv_in, -1, -1, -1);
  j["dec_res_half"] = list(t.dec_res_half, -1);
  j["dec_up"] = described(t.dec_up, -1, -1, -1);
  j["dec_res_full"] = list(t.dec_res_full, -1);
  j["dec_norm_out"] = described(t.dec_norm_out, -1);
  j["dec_conv_out"] = described(t.dec_conv_out, -1, -1, -1);
  j["classifier"] = described(t.classifier, -1, -1);
  return j;
}

ordered_json layers_json(const std::vector<WorldLayer>& layers, const WorldModelGraph& w) {
  WorldDims d;  // widths are not checked here: only the context the descriptions take
  ordered_json a = ordered_json::array();
  for (const WorldLayer& l : layers) {
    ordered_json j;
    j[w.uses_hsta ? "hsta" : "spatial"] = described(l.hsta, -1, w.uses_hsta);
    if (l.temporal.pose_conditioned)
      j["ccsa"] = described(l.temporal.ccsa, d);
    else
      j["temporal_attn"] = described(l.temporal.temporal_attn, d);
    a.push_back(std::move(j));
  }
  return a;
}

ordered_json world_json(const ModelGraph& g) {
  const WorldModelGraph& w = g.world;
  ordered_json j;
  j["variant"] = w.variant;
  j["dim"] = w.dim;
  j["codebook_size"] = w.codebook_size;
  j["pose_dim"] = w.pose_dim;
  j["pose_encoding"] = w.pose_encoding;
  j["attn_window"] = w.attn_window;
  if (!w.token_table.empty()) j["token_table"] = tensor_json(w.token_table);
  j["encoder"] = layers_json(w.encoder, w);
  j["middle"] = list(w.middle, -1);
  j["decoder"] = layers_json(w.decoder, w);
  j["head_norm"] = described(w.head_norm, -1, true);
  if (!w.head_proj.weight.empty()) j["head_proj"] = described(w.head_proj, -1, -1);
  return j;
}

ordered_json geo_json(const GeoHeadGraph& h) {
  ordered_json j;
  j["hidden"] = h.hidden;
  j["embed_dim"] = h.embed_dim;
  j["token_input"] = h.token_input;
  j["code_embed"] = tensor_json(h.code_embed);
  if (h.token_input) j["token_embed"] = tensor_json(h.token_embed);
  j["proj_in"] = described(h.proj_in, -1, -1);
  ordered_json blocks = ordered_json::array();
  for (const GeoBlock& b : h.blocks) blocks.push_back(described(b, -1, "", ""));
  j["blocks"] = std::move(blocks);
  j["proj_out"] = described(h.proj_out, -1, -1);
  j["prior_scale"] = num(h.prior_scale);
  j["history"] = h.history;
  j["prior"] = h.prior == GeoHeadGraph::Prior::kSoft ? "soft" : "nearest";
  j["empty_scale"] = num(h.empty_scale);
  j["head_region"] = h.head_unknown_only ? "unknown" : "all";
  j["rollout_feedback"] = h.rollout_feedback;
  return j;
}

}  // namespace

ordered_json graph_json(const ModelGraph& g) {
  ordered_json j;
  if (g.has_tokenizer) j["tokenizer"] = tokenizer_json(g.tokenizer);
  if (g.has_world_model) j["world_model"] = world_json(g);
  if (g.has_geo_head) j["geo_head"] = geo_json(g.geo);
  if (g.has_aligned) {
    TokenizerGraph grid = g.tokenizer;
    JsonVisitor v;
    describe_aligned_grid(v, grid);
    AlignedGraph a = g.aligned;
    describe(v, a, grid, g.world.dim);
    j["aligned"] = std::move(v.j);
  }
  return j;
}

}  // namespace occwm::cli
