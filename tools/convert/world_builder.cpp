// The world model graph from its config and tensors (docs/model.md "Stage 2"), with the
// conversion-time rewrites: BatchNorm -> ChannelAffine and the token embedding table.
#include <cstring>
#include <vector>

#include "block_builder.h"
#include "config.h"
#include "occwm/error.h"
#include "rewrites.h"

namespace occwm::convert {
namespace {

class WorldBuilder {
 public:
  WorldBuilder(BlockBuilder& b, const WorldConfig& c) : b_(b), fb_(b.fb()), c_(c) {}

  Offset<fbm::ChannelAffine> batch_norm(const std::string& name) {
    const Shape s{c_.dim};
    const auto w = b_.pool().consume(b_.part(), name + ".weight", s);
    const auto bias = b_.pool().consume(b_.part(), name + ".bias", s);
    const auto mean = b_.pool().consume(b_.part(), name + ".running_mean", s);
    const auto var = b_.pool().consume(b_.part(), name + ".running_var", s);
    int scale = -1, shift = -1;
    if (!w.empty() && !bias.empty() && !mean.empty() && !var.empty()) {
      const std::string q = b_.part() + "." + name;
      auto a = batch_norm_affine(w, bias, mean, var, kBatchNormEps, q);
      const std::vector<std::string> src{q + ".weight", q + ".bias", q + ".running_mean",
                                         q + ".running_var"};
      scale = b_.pool().add_derived(b_.part(), name + ".scale", s, std::move(a.scale), src);
      shift = b_.pool().add_derived(b_.part(), name + ".shift", s, std::move(a.shift), src);
    }
    return fbm::CreateChannelAffine(fb_, c_.dim, scale, shift, static_cast<float>(kBatchNormEps));
  }

  Offset<fbm::CausalConv3d> causal_conv(const std::string& name, std::array<int, 3> k) {
    const int w = b_.copy(name + ".weight", {c_.dim, c_.dim, k[0], k[1], k[2]});
    const int bias = b_.copy(name + ".bias", {c_.dim});
    const std::vector<int> kv(k.begin(), k.end());
    const auto kernel = fb_.CreateVector(kv);
    return fbm::CreateCausalConv3d(fb_, c_.dim, c_.dim, kernel, w, bias);
  }

  Offset<fbm::HstaBranch> branch(const std::string& name, std::array<int, 3> k1,
                                 std::array<int, 3> k2) {
    const auto norm = batch_norm(name + ".norm");
    const auto conv1 = causal_conv(name + ".conv1", k1);
    const auto conv2 = causal_conv(name + ".conv2", k2);
    return fbm::CreateHstaBranch(fb_, norm, conv1, conv2);
  }

  Offset<fbm::Hsta> hsta(const std::string& name) {
    // The `spatial` block is HSTA with every temporal extent dropped to 1.
    const bool spatial = !c_.uses_hsta;
    auto flat = [&](std::array<int, 3> k) {
      if (spatial) k[0] = 1;
      return k;
    };
    const auto long_b = branch(name + ".long", flat(c_.long_kernel), flat(c_.long_kernel));
    const auto short_b =
        branch(name + ".short", flat(c_.short_kernels[0]), flat(c_.short_kernels[1]));
    const auto fuse = b_.pointwise_conv3d(name + ".fuse", 2 * c_.dim, c_.dim);
    return fbm::CreateHsta(fb_, spatial, long_b, short_b, fuse);
  }

  Offset<fbm::Attention> attention(const std::string& name) {
    const int d = c_.dim;
    const auto q = b_.linear(name + ".q_proj", d, d);
    const auto k = b_.linear(name + ".k_proj", d, d);
    const auto v = b_.linear(name + ".v_proj", d, d);
    const auto o = b_.linear(name + ".out_proj", d, d);
    const int slopes = b_.copy(name + ".alibi_slopes", {c_.num_heads});
    return fbm::CreateAttention(fb_, d, c_.num_heads, d / c_.num_heads, c_.attn_window, q, k, v, o,
                                slopes);
  }

  Offset<fbm::Ffn> ffn(const std::string& name) {
    const auto fc1 = b_.linear(name + ".fc1", c_.dim, c_.ffn_dim);
    const auto fc2 = b_.linear(name + ".fc2", c_.ffn_dim, c_.dim);
    return fbm::CreateFfn(fb_, fc1, fc2);
  }

  Offset<fbm::WorldLayer> layer(const std::string& name) {
    const auto spatio = hsta(name + (c_.uses_hsta ? ".hsta" : ".spatial"));
    const auto eps = static_cast<float>(c_.norm_eps);
    if (c_.uses_ccsa) {
      const std::string n = name + ".ccsa";
      const auto fc1 = b_.linear(n + ".pose_mlp.fc1", c_.pose_dim, c_.pose_hidden);
      const auto fc2 = b_.linear(n + ".pose_mlp.fc2", c_.pose_hidden, c_.pose_hidden);
      const auto mod = b_.linear(n + ".modulation", c_.pose_hidden, 6 * c_.dim);
      const auto attn = attention(n + ".attn");
      const auto f = ffn(n + ".ffn");
      const auto ccsa = fbm::CreateCcsa(fb_, fc1, fc2, mod, attn, f, eps);
      return fbm::CreateWorldLayer(fb_, spatio, fbm::TemporalBlock::Ccsa, ccsa.Union());
    }
    const std::string n = name + ".temporal_attn";
    const auto attn = attention(n + ".attn");
    const auto f = ffn(n + ".ffn");
    const auto norm1 = b_.layer_norm(n + ".norm1", c_.dim, eps, true);
    const auto norm2 = b_.layer_norm(n + ".norm2", c_.dim, eps, true);
    const auto ta = fbm::CreateTemporalAttention(fb_, attn, f, norm1, norm2);
    return fbm::CreateWorldLayer(fb_, spatio, fbm::TemporalBlock::TemporalAttention, ta.Union());
  }

  OffsetVector<fbm::WorldLayer> stack(const std::string& prefix, int count) {
    std::vector<Offset<fbm::WorldLayer>> layers;
    for (int i = 0; i < count; ++i) layers.push_back(layer(prefix + "." + std::to_string(i)));
    return fb_.CreateVector(layers);
  }

  // input_embed: the codebook must be the tokenizer's, bit for bit; the table row k is
  // proj(codebook[k]).
  int token_table(const std::vector<float>& tok_codebook) {
    const int k = c_.codebook_size, d = c_.code_dim, cd = c_.dim;
    const auto cb = b_.pool().consume(b_.part(), "input_embed.codebook", {k, d});
    const auto w = b_.pool().consume(b_.part(), "input_embed.proj.weight", {cd, d});
    const auto bias = b_.pool().consume(b_.part(), "input_embed.proj.bias", {cd});
    if (!cb.empty() && cb.size() == tok_codebook.size() &&
        std::memcmp(cb.data(), tok_codebook.data(), cb.size() * sizeof(float)) != 0) {
      std::size_t first = 0, count = 0;
      for (std::size_t i = cb.size(); i-- > 0;) {
        if (std::memcmp(&cb[i], &tok_codebook[i], sizeof(float)) != 0) {
          first = i;
          ++count;
        }
      }
      throw FormatError(b_.part() +
                        ".input_embed.codebook differs from the tokenizer's "
                        "codebook.embedding.weight in " +
                        std::to_string(count) + " elements (first at flat index " +
                        std::to_string(first) +
                        "): the world model was trained with another tokenizer");
    }
    if (cb.empty() || w.empty() || bias.empty() || tok_codebook.empty()) return -1;
    const std::string q = b_.part() + ".input_embed";
    return b_.pool().add_derived(b_.part(), "input_embed.token_table", {k, cd},
                                 linear_of_rows(tok_codebook, k, d, w, bias, cd),
                                 {q + ".codebook", q + ".proj.weight", q + ".proj.bias"});
  }

 private:
  BlockBuilder& b_;
  flatbuffers::FlatBufferBuilder& fb_;
  const WorldConfig& c_;
};

}  // namespace

Offset<fbm::WorldModel> build_world_model(BlockBuilder& b, const WorldConfig& c,
                                          const std::vector<float>& codebook, bool aligned) {
  auto& fb = b.fb();
  WorldBuilder w(b, c);
  const int table = aligned ? -1 : w.token_table(codebook);
  const auto encoder = w.stack("encoder.layers", c.enc_layers);
  const auto middle = b.res_blocks("middle.blocks", c.mid_blocks, c.dim, c.mid_groups,
                                   static_cast<float>(c.norm_eps));
  const auto decoder = w.stack("decoder.layers", c.dec_layers);
  const auto head_norm =
      b.layer_norm(aligned ? "norm" : "head.norm", c.dim, static_cast<float>(c.norm_eps), true);
  const Offset<fbm::Linear> head_proj =
      aligned ? Offset<fbm::Linear>() : b.linear("head.proj", c.dim, c.codebook_size);
  const auto variant = fb.CreateString(c.variant);
  const auto pose_encoding = fb.CreateString(c.pose_encoding);
  const auto bias = fb.CreateString(c.temporal_bias);

  fbm::WorldModelBuilder m(fb);
  m.add_variant(variant);
  m.add_dim(c.dim);
  m.add_codebook_size(aligned ? 0 : c.codebook_size);
  m.add_code_dim(aligned ? 0 : c.code_dim);
  m.add_pose_dim(c.pose_dim);
  m.add_pose_encoding(pose_encoding);
  m.add_attn_window(c.attn_window);
  m.add_uses_hsta(c.uses_hsta);
  m.add_uses_ccsa(c.uses_ccsa);
  m.add_uses_pose(c.uses_ccsa);
  m.add_num_heads(c.num_heads);
  m.add_ffn_dim(c.ffn_dim);
  m.add_pose_hidden(c.pose_hidden);
  m.add_temporal_bias(bias);
  m.add_mid_groups(c.mid_groups);
  m.add_norm_eps(static_cast<float>(c.norm_eps));
  m.add_token_table(table);
  m.add_encoder(encoder);
  m.add_middle(middle);
  m.add_decoder(decoder);
  m.add_head_norm(head_norm);
  if (!aligned) m.add_head_proj(head_proj);
  return m.Finish();
}

}  // namespace occwm::convert
