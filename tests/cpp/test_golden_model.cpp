#include "test_golden_model.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <map>
#include <stdexcept>

#include "occwm/model_graph.h"
#include "test_sha256.h"

#ifndef OCCWM_GOLDEN_DIR
#error "OCCWM_GOLDEN_DIR must point at tests/golden"
#endif

namespace occwm::testing {
namespace {

constexpr std::uint64_t kSeed = 20240601;

std::uint64_t fnv1a64(const std::string& s) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : s) h = (h ^ c) * 0x100000001b3ull;
  return h;
}

std::uint64_t splitmix64(std::uint64_t x) {
  std::uint64_t z = x + 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

bool ends_with(const std::string& s, const std::string& e) {
  return s.size() >= e.size() && s.compare(s.size() - e.size(), e.size(), e) == 0;
}

std::vector<float> generate(const std::string& name, const std::vector<std::int64_t>& shape) {
  double center = 0.0, scale = 1.0;
  if (ends_with(name, "running_mean")) {
    scale = 0.125;
  } else if (ends_with(name, "running_var")) {
    center = 1.0;
    scale = 0.25;
  } else if (ends_with(name, "class_embed.embedding.weight") ||
             ends_with(name, "codebook.embedding.weight")) {
    scale = 1.0;
  } else if (ends_with(name, "bias")) {
    scale = 0.125;
  } else if (shape.size() == 1) {
    center = 1.0;
    scale = 0.125;
  } else {
    std::int64_t fan_in = 1;
    for (size_t i = 1; i < shape.size(); ++i) fan_in *= shape[i];
    int e = 0;
    while ((std::int64_t{1} << (2 * e)) < fan_in) ++e;
    scale = std::ldexp(1.0, -e);
  }
  std::int64_t n = 1;
  for (auto d : shape) n *= d;
  std::vector<float> v(static_cast<size_t>(n));
  const std::uint64_t base = fnv1a64(name) ^ kSeed;
  for (std::int64_t i = 0; i < n; ++i) {
    const std::uint64_t h = splitmix64(base + static_cast<std::uint64_t>(i));
    const float r = static_cast<float>(static_cast<std::int64_t>(h >> 48) - 32768) / 32768.0f;
    v[static_cast<size_t>(i)] = static_cast<float>(center) + r * static_cast<float>(scale);
  }
  return v;
}

struct Store {
  std::map<std::string, std::vector<float>> data;
  std::map<std::string, std::vector<std::int64_t>> shape;
};

class Builder {
 public:
  Builder(std::shared_ptr<Store> s, GoldenGraph& out) : s_(std::move(s)), out_(out) {}

  void add(const std::string& name, std::vector<std::int64_t> shape, std::vector<float> v,
           const std::string& sha = {}) {
    if (!sha.empty()) {
      ++out_.checked;
      if (testing::sha256_hex(v.data(), v.size() * sizeof(float)) != sha)
        out_.sha_mismatches.push_back(name);
    }
    s_->data[name] = std::move(v);
    s_->shape[name] = std::move(shape);
  }
  TensorView view(const std::string& name) const {
    auto it = s_->data.find(name);
    if (it == s_->data.end()) throw std::runtime_error("golden model: no tensor " + name);
    return {it->second.data(), s_->shape.at(name), name};
  }
  const std::vector<float>& values(const std::string& name) const { return s_->data.at(name); }
  const std::vector<std::int64_t>& shape(const std::string& name) const {
    return s_->shape.at(name);
  }

  Linear linear(const std::string& p) const {
    Linear l;
    l.weight = view(p + ".weight");
    l.bias = view(p + ".bias");
    l.out = static_cast<int>(l.weight.shape[0]);
    l.in = static_cast<int>(l.weight.numel() / l.weight.shape[0]);  // fuse: (C, 2C, 1, 1, 1)
    return l;
  }
  Conv2d conv2d(const std::string& p, int stride) const {
    Conv2d c;
    c.weight = view(p + ".weight");
    c.bias = view(p + ".bias");
    c.out = static_cast<int>(c.weight.shape[0]);
    c.in = static_cast<int>(c.weight.shape[1]);
    c.kernel = static_cast<int>(c.weight.shape[2]);
    c.stride = stride;
    c.pad = c.kernel / 2;
    return c;
  }
  GroupNorm group_norm(const std::string& p, int groups, float eps) const {
    GroupNorm g;
    g.weight = view(p + ".weight");
    g.bias = view(p + ".bias");
    g.channels = static_cast<int>(g.weight.numel());
    g.groups = groups;
    g.eps = eps;
    return g;
  }
  ResBlock2d res_block(const std::string& p, int groups, float eps) const {
    return {group_norm(p + ".norm1", groups, eps), conv2d(p + ".conv1", 1),
            group_norm(p + ".norm2", groups, eps), conv2d(p + ".conv2", 1)};
  }
  std::vector<ResBlock2d> res_blocks(const std::string& p, int count, int groups, float eps) const {
    std::vector<ResBlock2d> v;
    for (int i = 0; i < count; ++i)
      v.push_back(res_block(p + "." + std::to_string(i), groups, eps));
    return v;
  }
  LayerNorm layer_norm(const std::string& p, float eps, int channels, bool affine) const {
    LayerNorm n;
    n.channels = channels;
    n.eps = eps;
    n.affine = affine;
    if (affine) {
      n.weight = view(p + ".weight");
      n.bias = view(p + ".bias");
    }
    return n;
  }
  // Eval BatchNorm -> scale/shift (in double, as the converter does), stored as new tensors.
  ChannelAffine batch_norm(const std::string& p) {
    const auto& w = values(p + ".weight");
    const auto& b = values(p + ".bias");
    const auto& m = values(p + ".running_mean");
    const auto& v = values(p + ".running_var");
    std::vector<float> scale(w.size()), shift(w.size());
    for (size_t i = 0; i < w.size(); ++i) {
      const double s = static_cast<double>(w[i]) / std::sqrt(static_cast<double>(v[i]) + 1e-5);
      scale[i] = static_cast<float>(s);
      shift[i] = static_cast<float>(static_cast<double>(b[i]) - static_cast<double>(m[i]) * s);
    }
    const auto n = static_cast<std::int64_t>(w.size());
    add(p + ".scale", {n}, std::move(scale));
    add(p + ".shift", {n}, std::move(shift));
    ChannelAffine a;
    a.channels = static_cast<int>(n);
    a.scale = view(p + ".scale");
    a.shift = view(p + ".shift");
    return a;
  }
  CausalConv3d causal(const std::string& p) const {
    CausalConv3d c;
    c.weight = view(p + ".weight");
    c.bias = view(p + ".bias");
    const auto& s = c.weight.shape;
    c.out = static_cast<int>(s[0]);
    c.in = static_cast<int>(s[1]);
    c.kernel = {static_cast<int>(s[2]), static_cast<int>(s[3]), static_cast<int>(s[4])};
    return c;
  }

 private:
  std::shared_ptr<Store> s_;
  GoldenGraph& out_;
};

nlohmann::json read_json(const std::filesystem::path& p) {
  std::ifstream in(p);
  if (!in) throw std::runtime_error("cannot open " + p.string());
  return nlohmann::json::parse(in);
}

Attention attention(const Builder& b, const std::string& p, int dim, int heads, int window) {
  Attention a;
  a.dim = dim;
  a.heads = heads;
  a.head_dim = dim / heads;
  a.window = window;
  a.q_proj = b.linear(p + ".q_proj");
  a.k_proj = b.linear(p + ".k_proj");
  a.v_proj = b.linear(p + ".v_proj");
  a.out_proj = b.linear(p + ".out_proj");
  const auto& s = b.values(p + ".alibi_slopes");
  a.alibi_slopes.assign(s.begin(), s.end());
  return a;
}

}  // namespace

std::filesystem::path golden_dir() { return OCCWM_GOLDEN_DIR; }

GoldenGraph golden_graph(const std::string& preset, const std::string& variant,
                         int window_override) {
  GoldenGraph out;
  const auto doc = read_json(golden_dir() / preset /
                             (variant == "roboocc" ? "model.json" : "model-" + variant + ".json"));
  const auto& tc = doc.at("config").at("tokenizer");
  const auto& wc = doc.at("config").at("world_model");
  auto store = std::make_shared<Store>();
  Builder b(store, out);

  // Generate every exported tensor (check each against model.json's sha256).
  const auto& tok_t = doc.at("tokenizer").at("tensors");
  for (const auto& [name, info] : tok_t.items())
    b.add(name, info.at("shape").get<std::vector<std::int64_t>>(),
          generate(name, info.at("shape").get<std::vector<std::int64_t>>()),
          info.at("sha256").get<std::string>());
  const int heads = wc.at("num_heads").get<int>();
  const bool alibi = wc.at("temporal_bias").get<std::string>() == "alibi";
  for (const auto& [name, info] : doc.at("world_model").at("tensors").items()) {
    const auto shape = info.at("shape").get<std::vector<std::int64_t>>();
    std::vector<float> v;
    if (name == "input_embed.codebook") {
      v = b.values("codebook.embedding.weight");
    } else if (ends_with(name, "alibi_slopes")) {
      for (int h = 0; h < heads; ++h)
        v.push_back(alibi ? static_cast<float>(std::exp2(-8.0 * (h + 1) / heads)) : 0.0f);
    } else {
      v = generate(name, shape);
    }
    b.add(name, shape, std::move(v), info.at("sha256").get<std::string>());
  }

  auto g = std::make_shared<ModelGraph>();
  g->info.name = "golden-" + preset + "-" + variant;
  g->info.preset = preset;
  // tokenizer
  TokenizerGraph& t = g->tokenizer;
  const auto grid = tc.at("grid").get<std::vector<int>>();
  t.grid = {grid[0], grid[1], grid[2]};
  t.num_classes = tc.at("num_classes").get<int>();
  t.class_embed_dim = tc.at("class_embed_dim").get<int>();
  t.decoder_voxel_dim = tc.at("decoder_voxel_dim").get<int>();
  t.codebook_size = tc.at("codebook_size").get<int>();
  t.code_dim = tc.at("code_dim").get<int>();
  t.token_hw = {grid[0] / 2, grid[1] / 2};
  const int groups = tc.at("num_groups").get<int>();
  const int blocks = tc.at("num_res_blocks").get<int>();
  t.class_embed = b.view("class_embed.embedding.weight");
  t.enc_conv_in = b.conv2d("encoder.conv_in", 1);
  t.enc_res_full = b.res_blocks("encoder.res_full", blocks, groups, 1e-6f);
  t.enc_down = b.conv2d("encoder.down", 2);
  t.enc_res_half = b.res_blocks("encoder.res_half", blocks, groups, 1e-6f);
  t.enc_norm_out = b.group_norm("encoder.norm_out", groups, 1e-6f);
  t.enc_conv_out = b.conv2d("encoder.conv_out", 1);
  t.codebook = b.view("codebook.embedding.weight");
  {
    const auto& cb = b.values("codebook.embedding.weight");
    std::vector<float> norms(t.codebook_size);
    for (int k = 0; k < t.codebook_size; ++k) {
      double s = 0.0;
      for (int d = 0; d < t.code_dim; ++d) {
        const double e = static_cast<double>(cb[static_cast<size_t>(k) * t.code_dim + d]);
        s += e * e;
      }
      norms[k] = static_cast<float>(s);
    }
    b.add("codebook.code_norms", {t.codebook_size}, std::move(norms));
    t.code_norms = b.view("codebook.code_norms");
  }
  t.dec_conv_in = b.conv2d("decoder.conv_in", 1);
  t.dec_res_half = b.res_blocks("decoder.res_half", blocks, groups, 1e-6f);
  t.dec_up = b.conv2d("decoder.up", 1);
  t.dec_res_full = b.res_blocks("decoder.res_full", blocks, groups, 1e-6f);
  t.dec_norm_out = b.group_norm("decoder.norm_out", groups, 1e-6f);
  t.dec_conv_out = b.conv2d("decoder.conv_out", 1);
  t.classifier = b.linear("decoder.classifier");

  // world model
  g->has_world_model = true;
  WorldModelGraph& w = g->world;
  w.variant = wc.at("variant").get<std::string>();
  w.dim = wc.at("dim").get<int>();
  w.codebook_size = wc.at("codebook_size").get<int>();
  w.code_dim = wc.at("code_dim").get<int>();
  w.pose_dim = wc.at("pose_dim").get<int>();
  w.pose_encoding = wc.at("pose_encoding").get<std::string>();
  w.attn_window = window_override > 0 ? window_override : wc.at("attn_window").get<int>();
  w.uses_hsta = w.variant == "roboocc" || w.variant == "hsta-only";
  w.uses_ccsa = w.variant == "roboocc" || w.variant == "ccsa-only";
  w.uses_pose = w.uses_ccsa;
  const float eps = wc.at("norm_eps").get<float>();
  {
    const auto& cb = b.values("input_embed.codebook");
    const auto& pw = b.values("input_embed.proj.weight");
    const auto& pb = b.values("input_embed.proj.bias");
    std::vector<float> table(static_cast<size_t>(w.codebook_size) * w.dim);
    for (int k = 0; k < w.codebook_size; ++k)
      for (int c = 0; c < w.dim; ++c) {
        double s = static_cast<double>(pb[c]);
        for (int d = 0; d < w.code_dim; ++d)
          s += static_cast<double>(pw[static_cast<size_t>(c) * w.code_dim + d]) *
               static_cast<double>(cb[static_cast<size_t>(k) * w.code_dim + d]);
        table[static_cast<size_t>(k) * w.dim + c] = static_cast<float>(s);
      }
    b.add("input_embed.token_table", {w.codebook_size, w.dim}, std::move(table));
    w.token_table = b.view("input_embed.token_table");
  }
  const std::string spatio = w.uses_hsta ? ".hsta" : ".spatial";
  auto layers = [&](const std::string& stack, int count) {
    std::vector<WorldLayer> v;
    for (int i = 0; i < count; ++i) {
      const std::string p = stack + ".layers." + std::to_string(i);
      WorldLayer l;
      l.hsta.spatial = !w.uses_hsta;
      for (const char* br : {".long", ".short"}) {
        HstaBranch& hb = std::string(br) == ".long" ? l.hsta.long_branch : l.hsta.short_branch;
        hb.norm = b.batch_norm(p + spatio + br + ".norm");
        hb.conv1 = b.causal(p + spatio + br + ".conv1");
        hb.conv2 = b.causal(p + spatio + br + ".conv2");
      }
      l.hsta.fuse = b.linear(p + spatio + ".fuse");
      TemporalBlock& tb = l.temporal;
      tb.pose_conditioned = w.uses_ccsa;
      if (w.uses_ccsa) {
        const std::string c = p + ".ccsa";
        tb.ccsa.pose_fc1 = b.linear(c + ".pose_mlp.fc1");
        tb.ccsa.pose_fc2 = b.linear(c + ".pose_mlp.fc2");
        tb.ccsa.modulation = b.linear(c + ".modulation");
        tb.ccsa.attn = attention(b, c + ".attn", w.dim, heads, w.attn_window);
        tb.ccsa.ffn = {b.linear(c + ".ffn.fc1"), b.linear(c + ".ffn.fc2")};
        tb.ccsa.norm_eps = eps;
      } else {
        const std::string c = p + ".temporal_attn";
        tb.temporal_attn.attn = attention(b, c + ".attn", w.dim, heads, w.attn_window);
        tb.temporal_attn.ffn = {b.linear(c + ".ffn.fc1"), b.linear(c + ".ffn.fc2")};
        tb.temporal_attn.norm1 = b.layer_norm(c + ".norm1", eps, w.dim, true);
        tb.temporal_attn.norm2 = b.layer_norm(c + ".norm2", eps, w.dim, true);
      }
      v.push_back(std::move(l));
    }
    return v;
  };
  w.encoder = layers("encoder", wc.at("enc_layers").get<int>());
  w.middle = b.res_blocks("middle.blocks", wc.at("mid_blocks").get<int>(),
                          wc.at("mid_groups").get<int>(), eps);
  w.decoder = layers("decoder", wc.at("dec_layers").get<int>());
  w.head_norm = b.layer_norm("head.norm", eps, w.dim, true);
  w.head_proj = b.linear("head.proj");
  g->storage = store;
  out.graph = std::move(g);
  return out;
}

}  // namespace occwm::testing
