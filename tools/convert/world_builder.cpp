// The world model graph from its config and tensors (docs/model.md "Stage 2"), with the
// conversion-time rewrites: BatchNorm -> ChannelAffine and the token embedding table. Its
// layers' blocks are written from their descriptions (occwm/block_description.h).
#include <cstring>
#include <memory>
#include <vector>

#include "block_builder.h"
#include "config.h"
#include "description_writer.h"
#include "occwm/error.h"
#include "rewrites.h"

namespace occwm::convert {
namespace {

class WorldBuilder {
 public:
  WorldBuilder(BlockBuilder& b, const WorldConfig& c) : b_(b), fb_(b.fb()), c_(c) {}

  // BatchNorm `name` -> the ChannelAffine's scale and shift (rewrites.h), computed when the
  // description reaches them.
  void batch_norm(desc::WriteContext& ctx, const std::string& name) {
    auto shift = std::make_shared<std::vector<float>>();
    auto src = std::make_shared<std::vector<std::string>>();
    ctx.rewrites[name + ".scale"] = [this, name, shift, src]() {
      const Shape s{c_.dim};
      const auto w = b_.pool().consume(b_.part(), name + ".weight", s);
      const auto bias = b_.pool().consume(b_.part(), name + ".bias", s);
      const auto mean = b_.pool().consume(b_.part(), name + ".running_mean", s);
      const auto var = b_.pool().consume(b_.part(), name + ".running_var", s);
      if (w.empty() || bias.empty() || mean.empty() || var.empty()) return -1;
      const std::string q = b_.part() + "." + name;
      auto a = batch_norm_affine(w, bias, mean, var, kBatchNormEps, q);
      *src = {q + ".weight", q + ".bias", q + ".running_mean", q + ".running_var"};
      *shift = std::move(a.shift);
      return b_.pool().add_derived(b_.part(), name + ".scale", s, std::move(a.scale), *src);
    };
    ctx.rewrites[name + ".shift"] = [this, name, shift, src]() {
      if (src->empty()) return -1;
      return b_.pool().add_derived(b_.part(), name + ".shift", {c_.dim}, std::move(*shift), *src);
    };
  }

  WorldDims dims() const {
    WorldDims d;
    d.dim = c_.dim;
    d.heads = c_.num_heads;
    d.ffn = c_.ffn_dim;
    d.pose_dim = c_.pose_dim;
    d.pose_hidden = c_.pose_hidden;
    d.window = c_.attn_window;
    d.alibi = c_.temporal_bias == "alibi";
    d.norm_eps = static_cast<float>(c_.norm_eps);
    return d;
  }

  // HSTA (or `spatial`, every temporal extent dropped to 1) at export name `name`.
  Offset<fbm::Hsta> hsta(desc::WriteContext& ctx, const std::string& name) {
    const bool spatial = !c_.uses_hsta;
    auto flat = [&](std::array<int, 3> k) {
      if (spatial) k[0] = 1;
      return k;
    };
    Hsta h;
    h.long_branch.conv1.kernel = h.long_branch.conv2.kernel = flat(c_.long_kernel);
    h.short_branch.conv1.kernel = flat(c_.short_kernels[0]);
    h.short_branch.conv2.kernel = flat(c_.short_kernels[1]);
    h.spatial = spatial;
    for (const char* br : {".long", ".short"}) batch_norm(ctx, name + br + ".norm");
    // The exported 1x1x1 fuse conv is stored as the Linear it is.
    const int d = c_.dim;
    ctx.rewrites[name + ".fuse.weight"] = [this, name, d] {
      return b_.copy(name + ".fuse.weight", {d, 2 * d, 1, 1, 1}, {d, 2 * d});
    };
    return desc::write_block<fbm::Hsta>(ctx, name, desc::join(b_.part(), name), h, c_.dim,
                                        c_.uses_hsta);
  }

  Offset<fbm::WorldLayer> layer(const std::string& name) {
    desc::WriteContext ctx{fb_, b_.pool(), b_.part(), {}};
    const auto spatio = hsta(ctx, name + (c_.uses_hsta ? ".hsta" : ".spatial"));
    const auto eps = static_cast<float>(c_.norm_eps);
    Attention attn;
    attn.heads = c_.num_heads;
    attn.window = c_.attn_window;
    if (c_.uses_ccsa) {
      const std::string n = name + ".ccsa";
      Ccsa cc;
      cc.attn = attn;
      cc.norm_eps = eps;
      const auto ccsa = desc::write_block<fbm::Ccsa>(ctx, n, desc::join(b_.part(), n), cc, dims());
      return fbm::CreateWorldLayer(fb_, spatio, fbm::TemporalBlock::Ccsa, ccsa.Union());
    }
    const std::string n = name + ".temporal_attn";
    TemporalAttention ta;
    ta.attn = attn;
    for (LayerNorm* ln : {&ta.norm1, &ta.norm2}) {
      ln->eps = eps;
      ln->affine = true;
    }
    const auto t =
        desc::write_block<fbm::TemporalAttention>(ctx, n, desc::join(b_.part(), n), ta, dims());
    return fbm::CreateWorldLayer(fb_, spatio, fbm::TemporalBlock::TemporalAttention, t.Union());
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
