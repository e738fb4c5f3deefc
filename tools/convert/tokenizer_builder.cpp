// The tokenizer graph from its config and tensors (docs/model.md "Stage 1").
#include <vector>

#include "block_builder.h"
#include "config.h"
#include "rewrites.h"

namespace occwm::convert {
namespace {

constexpr float kTokenizerGroupNormEps = 1e-6f;  // fixed in the reference tokenizer

}  // namespace

Offset<fbm::Tokenizer> build_tokenizer(BlockBuilder& b, const TokenizerConfig& c,
                                       std::vector<float>& codebook) {
  auto& fb = b.fb();
  const int z = c.grid[2];
  const int c1 = c.channels[0], c2 = c.channels[1];
  const int groups = c.num_groups;
  const float eps = kTokenizerGroupNormEps;

  const int class_embed =
      b.copy("class_embed.embedding.weight", {c.num_classes + 1, c.class_embed_dim});
  const auto enc_conv_in = b.conv2d("encoder.conv_in", z * c.class_embed_dim, c1, 3, 1, 1);
  const auto enc_res_full = b.res_blocks("encoder.res_full", c.num_res_blocks, c1, groups, eps);
  const auto enc_down = b.conv2d("encoder.down", c1, c2, 3, 2, 1);
  const auto enc_res_half = b.res_blocks("encoder.res_half", c.num_res_blocks, c2, groups, eps);
  const auto enc_norm_out = b.group_norm("encoder.norm_out", c2, groups, eps);
  const auto enc_conv_out = b.conv2d("encoder.conv_out", c2, c.code_dim, 1, 1, 0);

  const int cb = b.copy("codebook.embedding.weight", {c.codebook_size, c.code_dim});
  codebook = b.pool().values(cb);
  int code_norms = -1;
  if (cb >= 0) {
    code_norms = b.pool().add_derived(b.part(), "codebook.code_norms", {c.codebook_size},
                                      squared_row_norms(codebook, c.codebook_size, c.code_dim),
                                      {b.part() + ".codebook.embedding.weight"});
  }

  const auto dec_conv_in = b.conv2d("decoder.conv_in", c.code_dim, c2, 3, 1, 1);
  const auto dec_res_half = b.res_blocks("decoder.res_half", c.num_res_blocks, c2, groups, eps);
  const auto dec_up = b.conv2d("decoder.up", c2, c1, 3, 1, 1);
  const auto dec_res_full = b.res_blocks("decoder.res_full", c.num_res_blocks, c1, groups, eps);
  const auto dec_norm_out = b.group_norm("decoder.norm_out", c1, groups, eps);
  const auto dec_conv_out = b.conv2d("decoder.conv_out", c1, z * c.decoder_voxel_dim, 1, 1, 0);
  const auto classifier = b.linear("decoder.classifier", c.decoder_voxel_dim, c.num_classes);

  const std::vector<int> grid(c.grid.begin(), c.grid.end());
  const auto grid_v = fb.CreateVector(grid);
  const std::vector<int> hw{c.grid[0] / 2, c.grid[1] / 2};
  const auto hw_v = fb.CreateVector(hw);
  const std::vector<int> ch{c1, c2};
  const auto ch_v = fb.CreateVector(ch);

  fbm::TokenizerBuilder t(fb);
  t.add_grid(grid_v);
  t.add_num_classes(c.num_classes);
  t.add_unknown_label(c.unknown_label);
  t.add_class_embed_dim(c.class_embed_dim);
  t.add_decoder_voxel_dim(c.decoder_voxel_dim);
  t.add_codebook_size(c.codebook_size);
  t.add_code_dim(c.code_dim);
  t.add_token_hw(hw_v);
  t.add_num_groups(groups);
  t.add_channels(ch_v);
  t.add_class_embed(class_embed);
  t.add_enc_conv_in(enc_conv_in);
  t.add_enc_res_full(enc_res_full);
  t.add_enc_down(enc_down);
  t.add_enc_res_half(enc_res_half);
  t.add_enc_norm_out(enc_norm_out);
  t.add_enc_conv_out(enc_conv_out);
  t.add_codebook(cb);
  t.add_code_norms(code_norms);
  t.add_dec_conv_in(dec_conv_in);
  t.add_dec_res_half(dec_res_half);
  t.add_dec_up(dec_up);
  t.add_dec_res_full(dec_res_full);
  t.add_dec_norm_out(dec_norm_out);
  t.add_dec_conv_out(dec_conv_out);
  t.add_classifier(classifier);
  return t.Finish();
}

}  // namespace occwm::convert
