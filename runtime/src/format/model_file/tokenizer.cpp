// The tokenizer graph: hyperparameters, then every block with the widths they imply.
#include <array>
#include <string>

#include "format/model_file/internal.h"

namespace occwm::detail {
namespace {

template <std::size_t N>
std::array<int, N> int_array(GraphReader& r, const flatbuffers::Vector<std::int32_t>* v,
                             const std::string& where, const char* field, int lo, int hi) {
  if (v == nullptr || v->size() != N) {
    r.fail(where, std::string(field) + " must have " + std::to_string(N) + " values");
  }
  std::array<int, N> a{};
  for (std::size_t i = 0; i < N; ++i) {
    a[i] = r.in_range(where, field, v->Get(static_cast<flatbuffers::uoffset_t>(i)), lo, hi);
  }
  return a;
}

}  // namespace

TokenizerGraph read_tokenizer(GraphReader& r, const fbm::Tokenizer* p) {
  const std::string w = "tokenizer";
  const auto& t = r.need(p, w);
  TokenizerGraph g;
  g.grid = int_array<3>(r, t.grid(), w, "grid", 1, kMaxGridDim);
  if (g.grid[0] % 2 != 0 || g.grid[1] % 2 != 0) {
    r.fail(w, "grid X and Y must be even (the encoder halves them)");
  }
  if (std::int64_t{g.grid[0]} * g.grid[1] * g.grid[2] > (std::int64_t{1} << 26)) {
    r.fail(w, "grid has too many voxels");
  }
  g.num_classes = r.in_range(w, "num_classes", t.num_classes(), 1, 254);
  g.unknown_label = r.in_range(w, "unknown_label", t.unknown_label(), g.num_classes, 255);
  g.class_embed_dim = r.in_range(w, "class_embed_dim", t.class_embed_dim(), 1, 1024);
  g.decoder_voxel_dim = r.in_range(w, "decoder_voxel_dim", t.decoder_voxel_dim(), 1, 1024);
  g.codebook_size = r.in_range(w, "codebook_size", t.codebook_size(), 1, 65536);
  g.code_dim = r.in_range(w, "code_dim", t.code_dim(), 1, 4096);
  g.token_hw = int_array<2>(r, t.token_hw(), w, "token_hw", 1, kMaxGridDim);
  if (g.token_hw[0] * 2 != g.grid[0] || g.token_hw[1] * 2 != g.grid[1]) {
    r.fail(w, "token_hw must be half the grid's X and Y");
  }
  const int z = g.grid[2];
  const int c_in = z * g.class_embed_dim;
  r.in_range(w, "grid Z x class_embed_dim", c_in, 1, kMaxChannels);
  r.in_range(w, "grid Z x decoder_voxel_dim", std::int64_t{z} * g.decoder_voxel_dim, 1,
             kMaxChannels);

  g.class_embed =
      r.tensor(w, "class_embed", t.class_embed(), {g.num_classes + 1, g.class_embed_dim});
  // encoder
  g.enc_conv_in = read_conv2d(r, t.enc_conv_in(), w + ".enc_conv_in", c_in, -1, 1);
  const int c1 = g.enc_conv_in.out;
  g.enc_res_full = read_res_blocks(r, t.enc_res_full(), w + ".enc_res_full", c1);
  g.enc_down = read_conv2d(r, t.enc_down(), w + ".enc_down", c1, -1, 2);
  const int c2 = g.enc_down.out;
  g.enc_res_half = read_res_blocks(r, t.enc_res_half(), w + ".enc_res_half", c2);
  g.enc_norm_out = read_group_norm(r, t.enc_norm_out(), w + ".enc_norm_out", c2);
  g.enc_conv_out = read_conv2d(r, t.enc_conv_out(), w + ".enc_conv_out", c2, g.code_dim, 1);
  // codebook
  g.codebook = r.tensor(w, "codebook", t.codebook(), {g.codebook_size, g.code_dim});
  g.code_norms = r.tensor(w, "code_norms", t.code_norms(), {g.codebook_size});
  // decoder
  g.dec_conv_in = read_conv2d(r, t.dec_conv_in(), w + ".dec_conv_in", g.code_dim, -1, 1);
  const int d2 = g.dec_conv_in.out;
  g.dec_res_half = read_res_blocks(r, t.dec_res_half(), w + ".dec_res_half", d2);
  g.dec_up = read_conv2d(r, t.dec_up(), w + ".dec_up", d2, -1, 1);
  const int d1 = g.dec_up.out;
  g.dec_res_full = read_res_blocks(r, t.dec_res_full(), w + ".dec_res_full", d1);
  g.dec_norm_out = read_group_norm(r, t.dec_norm_out(), w + ".dec_norm_out", d1);
  g.dec_conv_out =
      read_conv2d(r, t.dec_conv_out(), w + ".dec_conv_out", d1, z * g.decoder_voxel_dim, 1);
  g.classifier =
      read_linear(r, t.classifier(), w + ".classifier", g.decoder_voxel_dim, g.num_classes);

  if (const auto* ch = t.channels(); ch != nullptr) {
    if (ch->size() != 2 || ch->Get(0) != c1 || ch->Get(1) != c2) {
      r.fail(w, "channels disagree with the encoder's conv widths (" + std::to_string(c1) + ", " +
                    std::to_string(c2) + ")");
    }
  }
  return g;
}

}  // namespace occwm::detail
