// ModelGraph -> Prepared: consistency checks the engine relies on, and weight packing.
#include <algorithm>
#include <cmath>
#include <span>
#include <stdexcept>
#include <string>

#include "engine/prepared.h"
#include "kernels/limits.h"

namespace occwm::engine {
namespace {

using kernels::kMaxAttentionKeys;
using kernels::kMaxClasses;
using kernels::kMaxNormChannels;
using kernels::kMaxSegments;

[[noreturn]] void fail(const std::string& where, const std::string& what) {
  throw std::invalid_argument("model graph: " + where + ": " + what);
}

void need(bool ok, const std::string& where, const std::string& what) {
  if (!ok) fail(where, what);
}

std::span<const float> values(const TensorView& t, int64_t numel, const std::string& where) {
  if (t.data == nullptr) fail(where, "tensor " + t.name + " is missing");
  if (t.numel() != numel) {
    fail(where, "tensor " + t.name + " has " + std::to_string(t.numel()) + " elements, expected " +
                    std::to_string(numel));
  }
  return {t.data, static_cast<size_t>(numel)};
}

// bf16: also pack the bf16 copy (bf16 sessions use it; docs/runtime.md "bf16").
PackedWeights pack_linear(const Linear& l, int in, int out, const std::string& where,
                          bool bf16 = true) {
  need(l.in == in && l.out == out, where,
       "linear is " + std::to_string(l.in) + " -> " + std::to_string(l.out) + ", expected " +
           std::to_string(in) + " -> " + std::to_string(out));
  return kernels::pack_nk(values(l.weight, int64_t{out} * in, where), out, in,
                          values(l.bias, out, where), bf16);
}

void check_linear(const Linear& l, int in, int out, const std::string& where) {
  need(l.in == in && l.out == out, where, "unexpected linear shape");
  values(l.weight, int64_t{out} * in, where);
  values(l.bias, out, where);
}

Conv pack_conv2d(const Conv2d& c, int in, int out, int stride, const std::string& where) {
  need(c.in == in, where,
       "in_channels " + std::to_string(c.in) + ", expected " + std::to_string(in));
  need(out < 0 || c.out == out, where, "out_channels " + std::to_string(c.out));
  need(c.kernel % 2 == 1 && c.pad == c.kernel / 2, where,
       "needs an odd kernel with 'same' padding");
  need(c.stride == stride, where, "stride " + std::to_string(c.stride));
  need(c.kernel * c.kernel <= kMaxSegments, where, "kernel too large");
  Conv p;
  p.cin = c.in;
  p.cout = c.out;
  p.k = c.kernel;
  p.stride = c.stride;
  p.pad = c.pad;
  p.w = kernels::pack_conv(values(c.weight, int64_t{c.out} * c.in * c.kernel * c.kernel, where),
                           values(c.bias, c.out, where), c.out, c.in, 1, c.kernel, c.kernel);
  return p;
}

UpConv pack_upsample_conv(const Conv2d& c, int in, const std::string& where) {
  need(c.in == in, where,
       "in_channels " + std::to_string(c.in) + ", expected " + std::to_string(in));
  need(c.kernel == 3 && c.pad == 1 && c.stride == 1, where,
       "the conv after the upsampling must be 3x3, stride 1, padding 1");
  UpConv p;
  p.cin = c.in;
  p.cout = c.out;
  p.w = kernels::pack_upsample_conv(values(c.weight, int64_t{c.out} * c.in * 9, where),
                                    values(c.bias, c.out, where), c.out, c.in);
  return p;
}

Conv pack_causal(const CausalConv3d& c, int channels, const std::string& where) {
  need(c.in == channels && c.out == channels, where, "causal conv must map C -> C");
  const auto [kt, kx, ky] = c.kernel;
  need(kx == ky && kx % 2 == 1, where, "needs a square, odd spatial kernel");
  need(kt >= 1 && int64_t{kt} * kx * ky <= kMaxSegments, where, "kernel has too many taps");
  Conv p;
  p.cin = p.cout = channels;
  p.kt = kt;
  p.k = kx;
  p.pad = kx / 2;
  p.w = kernels::pack_conv(values(c.weight, int64_t{channels} * channels * kt * kx * ky, where),
                           values(c.bias, channels, where), channels, channels, kt, kx, ky);
  return p;
}

GroupNormP group_norm(const GroupNorm& g, int channels, const std::string& where) {
  need(g.channels == channels, where, "GroupNorm width " + std::to_string(g.channels));
  need(g.groups >= 1 && channels % g.groups == 0, where, "groups must divide channels");
  need(channels <= kMaxNormChannels, where, "too many channels");
  need(std::isfinite(g.eps) && g.eps > 0.0f, where, "eps must be positive");
  return {g.groups, g.eps, values(g.weight, channels, where).data(),
          values(g.bias, channels, where).data()};
}

ResBlockP res_block(const ResBlock2d& b, int channels, const std::string& name) {
  ResBlockP p;
  p.norm1 = group_norm(b.norm1, channels, name + ".norm1");
  p.conv1 = pack_conv2d(b.conv1, channels, channels, 1, name + ".conv1");
  p.norm2 = group_norm(b.norm2, channels, name + ".norm2");
  p.conv2 = pack_conv2d(b.conv2, channels, channels, 1, name + ".conv2");
  need(p.conv1.k == 3 && p.conv2.k == 3, name, "residual block convs must be 3x3");
  p.name = name;
  return p;
}

std::vector<ResBlockP> res_blocks(const std::vector<ResBlock2d>& v, int channels,
                                  const std::string& prefix, int* max_groups) {
  std::vector<ResBlockP> out;
  for (size_t i = 0; i < v.size(); ++i) {
    out.push_back(res_block(v[i], channels, prefix + "." + std::to_string(i)));
    *max_groups = std::max({*max_groups, out.back().norm1.groups, out.back().norm2.groups});
  }
  return out;
}

// The encoder's conv_in over the class embedding, folded into prefix tables (kernels/label_conv.h).
kernels::LabelConv fold_conv_in(const Conv2d& c, const TokenizerP& t) {
  const std::string where = "encoder.conv_in";
  const int in = t.gz * t.embed_dim;
  need(c.in == in, where,
       "in_channels " + std::to_string(c.in) + ", expected " + std::to_string(in));
  need(c.kernel % 2 == 1 && c.pad == c.kernel / 2, where,
       "needs an odd kernel with 'same' padding");
  need(c.stride == 1, where, "stride " + std::to_string(c.stride));
  need(c.kernel * c.kernel <= kMaxSegments, where, "kernel too large");
  need(c.out >= 1, where, "no output channels");
  const int rows = t.classes + 1;
  try {
    return kernels::fold_label_conv(
        values(c.weight, int64_t{c.out} * c.in * c.kernel * c.kernel, where),
        values(c.bias, c.out, where), c.out, t.gz, t.embed_dim,
        {t.class_embed, static_cast<std::size_t>(rows) * t.embed_dim}, rows, c.kernel);
  } catch (const std::invalid_argument& e) {
    fail(where, e.what());
  }
}

TokenizerP prepare_tokenizer(const TokenizerGraph& g) {
  TokenizerP t;
  const std::string w = "tokenizer";
  t.gx = g.grid[0];
  t.gy = g.grid[1];
  t.gz = g.grid[2];
  need(t.gx > 0 && t.gy > 0 && t.gz > 0 && t.gx % 2 == 0 && t.gy % 2 == 0, w, "bad grid");
  t.hx = g.token_hw[0];
  t.hy = g.token_hw[1];
  need(t.hx * 2 == t.gx && t.hy * 2 == t.gy, w, "token grid must be half the voxel grid");
  t.embed_dim = g.class_embed_dim;
  t.voxel_dim = g.decoder_voxel_dim;
  t.classes = g.num_classes;
  t.unknown_label = g.unknown_label;
  need(t.classes >= 1 && t.classes <= kMaxClasses && t.classes <= 255, w,
       "unsupported class count");
  need(t.unknown_label == 255, w, "the unknown label must be 255");
  t.codes = g.codebook_size;
  t.code_dim = g.code_dim;
  need(t.codes >= 1 && t.code_dim >= 1, w, "empty codebook");
  need(t.embed_dim >= 1 && t.voxel_dim >= 1, w, "embedding widths must be positive");
  t.class_embed =
      values(g.class_embed, int64_t{t.classes + 1} * t.embed_dim, w + ".class_embed").data();

  t.enc_in = fold_conv_in(g.enc_conv_in, t);
  t.c1 = t.enc_in.cout;
  t.enc_full = res_blocks(g.enc_res_full, t.c1, "encoder.res_full", &t.max_groups);
  t.enc_down = pack_conv2d(g.enc_down, t.c1, -1, 2, "encoder.down");
  t.c2 = t.enc_down.cout;
  need(t.enc_down.k == 3, "encoder.down", "the downsampling conv must be 3x3");
  t.enc_half = res_blocks(g.enc_res_half, t.c2, "encoder.res_half", &t.max_groups);
  t.enc_norm = group_norm(g.enc_norm_out, t.c2, "encoder.norm_out");
  t.enc_out = pack_conv2d(g.enc_conv_out, t.c2, t.code_dim, 1, "encoder.conv_out");
  need(t.enc_out.k == 1, "encoder.conv_out", "must be 1x1");
  t.max_groups = std::max(t.max_groups, t.enc_norm.groups);

  const auto cb = values(g.codebook, int64_t{t.codes} * t.code_dim, "codebook");
  const auto norms = values(g.code_norms, t.codes, "codebook.code_norms");
  t.codebook = cb.data();
  std::vector<float> neg2(cb.size());
  for (size_t i = 0; i < cb.size(); ++i) neg2[i] = -2.0f * cb[i];  // exact
  // fp32 only: the nearest code is decided by small differences of distances.
  t.code_dist = kernels::pack_nk(neg2, t.codes, t.code_dim, norms, false);

  t.dec_in = pack_conv2d(g.dec_conv_in, t.code_dim, -1, 1, "decoder.conv_in");
  const int d2 = t.dec_in.cout;
  t.dec_half = res_blocks(g.dec_res_half, d2, "decoder.res_half", &t.max_groups);
  t.dec_up = pack_upsample_conv(g.dec_up, d2, "decoder.up");
  const int d1 = t.dec_up.cout;
  t.dec_full = res_blocks(g.dec_res_full, d1, "decoder.res_full", &t.max_groups);
  t.dec_norm = group_norm(g.dec_norm_out, d1, "decoder.norm_out");
  t.dec_out = pack_conv2d(g.dec_conv_out, d1, t.gz * t.voxel_dim, 1, "decoder.conv_out");
  need(t.dec_out.k == 1, "decoder.conv_out", "must be 1x1");
  t.max_groups = std::max(t.max_groups, t.dec_norm.groups);
  check_linear(g.classifier, t.voxel_dim, t.classes, "decoder.classifier");
  t.cls_w = g.classifier.weight.data;
  t.cls_b = g.classifier.bias.data;
  // the decoder's half-res width must allow the shared buffers to hold either stage
  need(d2 >= 1 && d1 >= 1, w, "bad decoder widths");
  return t;
}

AttentionP attention(const Attention& a, int dim, const std::string& where) {
  AttentionP p;
  need(a.dim == dim && a.heads >= 1 && a.heads * a.head_dim == dim, where,
       "heads x head_dim must equal the width");
  need(a.window >= 1 && a.window <= kMaxAttentionKeys, where,
       "window must be 1.." + std::to_string(kMaxAttentionKeys));
  need(static_cast<int>(a.alibi_slopes.size()) == a.heads, where, "one ALiBi slope per head");
  for (float s : a.alibi_slopes) need(std::isfinite(s), where, "ALiBi slope is not finite");
  p.heads = a.heads;
  p.head_dim = a.head_dim;
  p.window = a.window;
  p.slopes = a.alibi_slopes;
  p.q = pack_linear(a.q_proj, dim, dim, where + ".q_proj");
  p.k = pack_linear(a.k_proj, dim, dim, where + ".k_proj");
  p.v = pack_linear(a.v_proj, dim, dim, where + ".v_proj");
  p.o = pack_linear(a.out_proj, dim, dim, where + ".out_proj");
  return p;
}

LayerP layer(const WorldLayer& l, const WorldModelGraph& g, const std::string& prefix,
             bool temporal_first, WorldP& w) {
  LayerP p;
  p.temporal_first = temporal_first;
  const int c = g.dim;
  const Hsta& h = l.hsta;
  p.spatio.name = prefix + (g.uses_hsta ? ".hsta" : ".spatial");
  const std::string& sn = p.spatio.name;
  for (const auto* br : {&h.long_branch, &h.short_branch}) {
    BranchP& b = br == &h.long_branch ? p.spatio.lng : p.spatio.shrt;
    const std::string bn = sn + (br == &h.long_branch ? ".long" : ".short");
    need(br->norm.channels == c, bn + ".norm", "width must be C");
    b.scale = values(br->norm.scale, c, bn + ".norm").data();
    b.shift = values(br->norm.shift, c, bn + ".norm").data();
    b.conv1 = pack_causal(br->conv1, c, bn + ".conv1");
    b.conv2 = pack_causal(br->conv2, c, bn + ".conv2");
    if (!g.uses_hsta) need(b.conv1.kt == 1 && b.conv2.kt == 1, bn, "spatial block with kt > 1");
  }
  p.spatio.fuse = pack_linear(h.fuse, 2 * c, c, sn + ".fuse");

  const TemporalBlock& t = l.temporal;
  TemporalP& tp = p.temporal;
  tp.pose = t.pose_conditioned;
  need(tp.pose == g.uses_ccsa, prefix, "temporal block kind disagrees with the variant");
  tp.name = prefix + (tp.pose ? ".ccsa" : ".temporal_attn");
  tp.cond_name = tp.name + ".conditions";
  const Attention& a = tp.pose ? t.ccsa.attn : t.temporal_attn.attn;
  const Ffn& f = tp.pose ? t.ccsa.ffn : t.temporal_attn.ffn;
  tp.attn = attention(a, c, tp.name + ".attn");
  need(f.fc1.in == c && f.fc2.out == c && f.fc1.out == f.fc2.in, tp.name + ".ffn", "bad widths");
  tp.ffn = f.fc1.out;
  w.ffn = std::max(w.ffn, tp.ffn);
  tp.fc1 = pack_linear(f.fc1, c, tp.ffn, tp.name + ".ffn.fc1");
  tp.fc2 = pack_linear(f.fc2, tp.ffn, c, tp.name + ".ffn.fc2");
  if (tp.pose) {
    const Ccsa& cc = t.ccsa;
    const int hid = cc.pose_fc1.out;
    check_linear(cc.pose_fc1, g.pose_dim, hid, tp.name + ".pose_mlp.fc1");
    check_linear(cc.pose_fc2, hid, hid, tp.name + ".pose_mlp.fc2");
    check_linear(cc.modulation, hid, 6 * c, tp.name + ".modulation");
    need(std::isfinite(cc.norm_eps) && cc.norm_eps > 0.0f, tp.name, "eps must be positive");
    tp.pose_fc1 = &cc.pose_fc1;
    tp.pose_fc2 = &cc.pose_fc2;
    tp.modulation = &cc.modulation;
    tp.eps = cc.norm_eps;
    w.max_pose_hidden = std::max(w.max_pose_hidden, hid);
  } else {
    const TemporalAttention& ta = t.temporal_attn;
    need(ta.norm1.affine && ta.norm2.affine && ta.norm1.channels == c && ta.norm2.channels == c,
         tp.name, "needs affine LayerNorms of width C");
    need(std::isfinite(ta.norm1.eps) && ta.norm1.eps > 0.0f && ta.norm2.eps == ta.norm1.eps,
         tp.name, "LayerNorm eps must be positive and equal");
    tp.eps = ta.norm1.eps;
    tp.n1w = values(ta.norm1.weight, c, tp.name + ".norm1").data();
    tp.n1b = values(ta.norm1.bias, c, tp.name + ".norm1").data();
    tp.n2w = values(ta.norm2.weight, c, tp.name + ".norm2").data();
    tp.n2b = values(ta.norm2.bias, c, tp.name + ".norm2").data();
  }
  return p;
}

// A separable block (the geometry head's, the aligned fusion's voxel context) of `c` channels:
// the depthwise weights tap-major ([k^3][C]), the pointwise packed for the GEMM.
GeoBlockP separable_block(const GeoBlock& gb, int c, const std::string& name) {
  GeoBlockP bp;
  bp.name = name;
  bp.k = gb.depthwise.kernel;
  bp.dilation = gb.depthwise.dilation;
  need(gb.depthwise.channels == c, bp.name, "depthwise channels differ from the hidden width");
  need(bp.k % 2 == 1 && bp.k <= 7 && bp.dilation >= 1, bp.name, "unsupported depthwise conv");
  const int taps = bp.k * bp.k * bp.k;
  const auto dw = values(gb.depthwise.weight, int64_t{c} * taps, bp.name + ".depthwise");
  bp.dw.resize(static_cast<size_t>(taps) * c);
  for (int ch = 0; ch < c; ++ch)
    for (int tap = 0; tap < taps; ++tap) bp.dw[tap * c + ch] = dw[ch * taps + tap];
  bp.pw = pack_linear(gb.pointwise, c, c, bp.name + ".pointwise");
  return bp;
}

// The grid, classes and unknown label of an aligned model (it has no tokenizer).
TokenizerP aligned_grid(const TokenizerGraph& g, int pool) {
  TokenizerP t;
  const std::string w = "aligned";
  t.gx = g.grid[0];
  t.gy = g.grid[1];
  t.gz = g.grid[2];
  need(t.gx > 0 && t.gy > 0 && t.gz > 0 && pool >= 1 && t.gx % pool == 0 && t.gy % pool == 0, w,
       "bad grid");
  t.hx = g.token_hw[0];
  t.hy = g.token_hw[1];
  need(t.hx * pool == t.gx && t.hy * pool == t.gy, w, "cell grid must be the grid / pool");
  t.classes = g.num_classes;
  t.unknown_label = g.unknown_label;
  need(t.classes >= 2 && t.classes <= kernels::kAlignedMaxClasses, w, "unsupported class count");
  need(t.unknown_label == 255, w, "the unknown label must be 255");
  return t;
}

AlignedP prepare_aligned(const AlignedGraph& g, const TokenizerP& t, const WorldP& w,
                         float voxel_size) {
  AlignedP a;
  const std::string n = "aligned";
  a.shape.nx = t.gx;
  a.shape.ny = t.gy;
  a.shape.nz = t.gz;
  a.shape.classes = g.num_classes;
  a.shape.unknown = t.unknown_label;
  a.shape.pool = g.pool;
  need(g.num_classes == t.classes, n, "class count differs from the grid's");
  need(g.history >= 1 && g.history <= AlignedGraph::kMaxHistory, n, "history out of range");
  a.history = g.history;
  need(g.empty_scale > 0.0f && g.empty_scale <= 1.0f && g.prior_eps > 0.0f && g.prior_eps <= 1.0f,
       n, "empty_scale or prior_eps out of range");
  a.prior = {g.empty_scale, g.prior_eps, g.prior_known};
  a.voxel_size = voxel_size;
  need(std::isfinite(voxel_size) && voxel_size > 0.0f, n, "the grid's voxel size is not positive");
  a.embed = pack_linear(g.embed, a.shape.features(), w.dim, n + ".embed");
  const int per_cell = g.pool * g.pool * t.gz * g.num_classes;
  a.unpool = pack_linear(g.unpool, w.dim, per_cell, n + ".unpool");
  need(std::isfinite(g.prior_scale), n, "prior_scale is not finite");
  a.prior_scale = g.prior_scale;
  need(g.gate_power >= 0.0f && g.gate_power <= AlignedGraph::kMaxGatePower, n,
       "gate_power out of range");
  a.gate_power = g.gate_power;
  a.has_fusion = g.has_fusion;
  if (a.has_fusion) {
    const int k = g.num_classes, in = 2 * k + (g.prior_known ? 1 : 0);
    const int hidden = g.fusion_in.out;
    need(hidden >= 1 && hidden <= kernels::kAlignedMaxFusion, n, "fusion width out of range");
    check_linear(g.fusion_in, in, hidden, n + ".fusion_in");
    check_linear(g.fusion_out, hidden, k, n + ".fusion_out");
    a.fusion.hidden = hidden;
    a.fusion.known_input = g.prior_known;
    a.fusion.w_in = g.fusion_in.weight.data;
    a.fusion.b_in = g.fusion_in.bias.data;
    a.fusion.w_out = g.fusion_out.weight.data;
    a.fusion.b_out = g.fusion_out.bias.data;
    a.fusion_in = pack_linear(g.fusion_in, in, hidden, n + ".fusion_in");
    a.fusion_out = pack_linear(g.fusion_out, hidden, k, n + ".fusion_out");
    for (size_t i = 0; i < g.fusion_blocks.size(); ++i)
      a.fusion_blocks.push_back(
          separable_block(g.fusion_blocks[i], hidden, n + ".fusion_blocks." + std::to_string(i)));
  }
  return a;
}

WorldP prepare_world(const WorldModelGraph& g, const TokenizerP& tok, bool aligned) {
  WorldP w;
  const std::string n = "world_model";
  w.dim = g.dim;
  need(w.dim >= 1 && w.dim <= kMaxNormChannels, n, "unsupported width");
  w.codes = g.codebook_size;
  need(w.codes == tok.codes, n, "codebook size differs from the tokenizer's");
  need(aligned == (w.codes == 0), n, aligned ? "an aligned model has no codebook" : "no codebook");
  w.pose_dim = g.pose_dim;
  need(!g.uses_pose || w.pose_dim == 18, n, "pose_dim must be 18 (rel_cam_grid_9d_x2)");
  need(!g.uses_pose || g.pose_encoding == "rel_cam_grid_9d_x2", n,
       "unsupported pose encoding \"" + g.pose_encoding + "\"");
  need(g.uses_pose == g.uses_ccsa, n, "uses_pose must equal uses_ccsa");
  w.uses_pose = g.uses_pose;
  w.window = g.attn_window;
  need(!g.encoder.empty() && !g.decoder.empty(), n, "needs encoder and decoder layers");
  if (!aligned)
    w.token_table = values(g.token_table, int64_t{w.codes} * w.dim, n + ".token_table").data();
  for (size_t i = 0; i < g.encoder.size(); ++i)
    w.encoder.push_back(layer(g.encoder[i], g, "encoder.layers." + std::to_string(i), false, w));
  w.middle = res_blocks(g.middle, w.dim, "middle.blocks", &w.max_groups);
  for (size_t i = 0; i < g.decoder.size(); ++i)
    w.decoder.push_back(layer(g.decoder[i], g, "decoder.layers." + std::to_string(i), true, w));
  for (const auto* v : {&w.encoder, &w.decoder})
    for (const LayerP& l : *v)
      need(l.temporal.attn.window == w.window, n, "every attention must use attn_window");
  need(g.head_norm.affine && g.head_norm.channels == w.dim, "head.norm",
       "needs an affine LayerNorm");
  need(std::isfinite(g.head_norm.eps) && g.head_norm.eps > 0.0f, "head.norm", "bad eps");
  w.head_w = values(g.head_norm.weight, w.dim, "head.norm").data();
  w.head_b = values(g.head_norm.bias, w.dim, "head.norm").data();
  w.head_eps = g.head_norm.eps;
  if (!aligned) w.head = pack_linear(g.head_proj, w.dim, w.codes, "head.proj");
  return w;
}

// proj_in over [code_embed E | histogram 14 | offset 3 | token_embed E]: the embeddings and
// the bias fold into per-code rows (every voxel has exactly one code and one token class), the
// histogram and offset columns become rows of per-feature weights.
GeoP prepare_geo(const GeoHeadGraph& g, const TokenizerP& t) {
  const std::string where = "geo_head";
  GeoP p;
  const int c = g.hidden, e = g.embed_dim, codes = GeoHeadGraph::kNumCodes;
  need(c >= 1 && c <= 256, where, "hidden width " + std::to_string(c) + " is outside 1..256");
  need(t.classes + 2 == codes, where, "the warp codes need 12 tokenizer classes");
  p.channels = c;
  p.classes = t.classes;
  p.token_input = g.token_input;
  const int in = e * (g.token_input ? 2 : 1) + codes + 3;
  const auto w = values(g.proj_in.weight, int64_t{c} * in, where + ".proj_in");
  const auto b = values(g.proj_in.bias, c, where + ".proj_in");
  const auto ce = values(g.code_embed, int64_t{codes} * e, where + ".code_embed");
  p.code_tab.resize(static_cast<size_t>(codes) * c);
  p.hist_tab.resize(static_cast<size_t>(codes) * c);
  p.off_w.resize(static_cast<size_t>(3) * c);
  for (int k = 0; k < codes; ++k)
    for (int o = 0; o < c; ++o) {
      double s = static_cast<double>(b[o]);
      for (int d = 0; d < e; ++d)
        s += static_cast<double>(w[o * in + d]) * static_cast<double>(ce[k * e + d]);
      p.code_tab[k * c + o] = static_cast<float>(s);
      p.hist_tab[k * c + o] = w[o * in + e + k];
    }
  for (int a = 0; a < 3; ++a)
    for (int o = 0; o < c; ++o) p.off_w[a * c + o] = w[o * in + e + codes + a];
  if (g.token_input) {
    const auto te = values(g.token_embed, int64_t{t.classes} * e, where + ".token_embed");
    p.tok_tab.resize(static_cast<size_t>(t.classes) * c);
    const int base = e + codes + 3;
    for (int k = 0; k < t.classes; ++k)
      for (int o = 0; o < c; ++o) {
        double s = 0;
        for (int d = 0; d < e; ++d)
          s += static_cast<double>(w[o * in + base + d]) * static_cast<double>(te[k * e + d]);
        p.tok_tab[k * c + o] = static_cast<float>(s);
      }
  }
  for (size_t i = 0; i < g.blocks.size(); ++i)
    p.blocks.push_back(separable_block(g.blocks[i], c, where + ".blocks." + std::to_string(i)));
  p.proj_out = pack_linear(g.proj_out, c, t.classes, where + ".proj_out");
  p.prior_scale = g.prior_scale;
  need(g.history >= 1 && g.history <= GeoHeadGraph::kMaxHistory, where,
       "history outside 1.." + std::to_string(GeoHeadGraph::kMaxHistory) + " frames");
  need(!(g.rollout_feedback && g.history != 1), where, "rollout feedback needs history 1");
  p.history = g.history;
  p.soft_prior = g.prior == GeoHeadGraph::Prior::kSoft;
  p.empty_scale = g.empty_scale;
  p.unknown_only = g.head_unknown_only;
  p.rollout_feedback = g.rollout_feedback;
  return p;
}

}  // namespace

Prepared prepare(const ModelGraph& graph) {
  Prepared p;
  p.has_aligned = graph.has_aligned;
  p.has_tok = graph.has_tokenizer;
  need(p.has_tok != p.has_aligned, "model", "exactly one of a tokenizer and an aligned block");
  p.tok = p.has_tok ? prepare_tokenizer(graph.tokenizer)
                    : aligned_grid(graph.tokenizer, graph.aligned.pool);
  p.has_world = graph.has_world_model;
  need(p.has_world || !p.has_aligned, "aligned", "the aligned block needs the world model");
  if (p.has_world) p.world = prepare_world(graph.world, p.tok, p.has_aligned);
  if (p.has_aligned) {
    need(!graph.has_geo_head, "aligned", "an aligned model has no geometry head");
    p.aligned = prepare_aligned(graph.aligned, p.tok, p.world, graph.info.voxel_size);
  }
  p.has_geo = graph.has_geo_head;
  if (p.has_geo) {
    need(p.has_world, "geo_head", "a geometry head needs the world model");
    p.geo = prepare_geo(graph.geo, p.tok);
    p.geo.voxel_size = graph.info.voxel_size;
    need(std::isfinite(p.geo.voxel_size) && p.geo.voxel_size > 0.0f, "geo_head",
         "the grid's voxel size is not positive");
  }
  return p;
}

}  // namespace occwm::engine
