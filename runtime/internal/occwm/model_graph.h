// The in-memory RoboOccWorld graph: what the model loader produces from a verified .occwm file
// (model_file.h) and what the runtime executes (model.h / session.h). Plain typed blocks with
// their hyperparameters and read-only views of their weights; no behaviour.
//
// Weight views point into the loaded file's buffer (kept alive by ModelGraph::storage), so a
// graph is immutable and can be shared by any number of sessions and threads.
//
// Layouts (docs/export-format.md): Conv2d weight (C_out, C_in, kx, ky); causal Conv3d weight
// (C_out, C_in, kt, kx, ky), tap kt-1 multiplies the current frame; Linear weight (out, in),
// y = x W^T + b. Spatial axes are (X, Y) in that order.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "occwm/limits.h"
#include "occwm/model_info.h"
#include "occwm/sequence.h"

namespace occwm {

// A read-only float32 tensor inside the model buffer (64-byte aligned when loaded from a file).
struct TensorView {
  const float* data = nullptr;
  std::vector<int64_t> shape;
  std::string name;  // the exported tensor name (docs/export-format.md), for messages

  int64_t numel() const {
    int64_t n = 1;
    for (int64_t d : shape) n *= d;
    return n;
  }
  bool empty() const { return data == nullptr; }
};

struct Linear {  // y = x W^T + b
  int in = 0, out = 0;
  TensorView weight;  // (out, in)
  TensorView bias;    // (out)
};

struct Conv2d {  // 'same'-style zero padding `pad`, square kernel
  int in = 0, out = 0, kernel = 3, stride = 1, pad = 1;
  TensorView weight;  // (out, in, kernel, kernel)
  TensorView bias;    // (out)
};

struct GroupNorm {
  int channels = 0, groups = 1;
  float eps = 1e-6f;
  TensorView weight, bias;  // (channels)
};

struct LayerNorm {  // over the channel vector of one cell
  int channels = 0;
  float eps = 1e-6f;
  bool affine = false;
  TensorView weight, bias;  // (channels), empty when !affine
};

// GN -> SiLU -> conv3x3 -> GN -> SiLU -> conv3x3, plus the input (tokenizer and middle blocks).
struct ResBlock2d {
  GroupNorm norm1;
  Conv2d conv1;
  GroupNorm norm2;
  Conv2d conv2;
};

// Causal in time (k_t - 1 zero frames on the past side), 'same' zero padding in space.
struct CausalConv3d {
  int in = 0, out = 0;
  std::array<int, 3> kernel{1, 1, 1};  // (kt, kx, ky), kx and ky odd
  TensorView weight;                   // (out, in, kt, kx, ky), tap 0 = oldest frame
  TensorView bias;                     // (out)
};

// Eval-mode BatchNorm3d as a per-channel affine y = scale * x + shift, precomputed by the
// converter from (weight, bias, running_mean, running_var, eps). Applied before the causal
// padding of the following conv: never folded into it (docs/model.md "HSTA").
struct ChannelAffine {
  int channels = 0;
  TensorView scale, shift;   // (channels)
  float source_eps = 1e-5f;  // the BatchNorm eps the converter used (informational)
};

// One HSTA branch: S1 = ReLU(conv1(norm(x))), S2 = ReLU(conv2(S1) + x).
struct HstaBranch {
  ChannelAffine norm;
  CausalConv3d conv1, conv2;
};

// HSTA (or its per-frame twin `spatial` when every temporal kernel is 1):
// out = fuse(cat[long(x), short(x)]), fuse a 1x1x1 conv 2C -> C (input channels 0..C-1 = long).
struct Hsta {
  bool spatial = false;  // the `spatial` variant block (all kt == 1)
  HstaBranch long_branch, short_branch;
  Linear fuse;  // (C, 2C) per cell
};

// Multi-head causal attention per BEV cell across time, window W, ALiBi bias -slope_h * (t - s).
struct Attention {
  int dim = 0, heads = 1, head_dim = 0, window = 16;
  Linear q_proj, k_proj, v_proj, out_proj;
  std::vector<float> alibi_slopes;  // (heads); all zero when temporal_bias = "none"
};

struct Ffn {  // fc2(SiLU(fc1(x)))
  Linear fc1, fc2;
};

// CCSA: T_P = fc2(SiLU(fc1(P))); (a1,b1,g1,a2,b2,g2) = modulation(SiLU(T_P));
// o1 = LN(a1 * attn(x) + x) * (1 + b1) + g1; o2 = LN(a2 * ffn(o1) + o1) * (1 + b2) + g2.
struct Ccsa {
  Linear pose_fc1, pose_fc2;  // pose_dim -> pose_hidden -> pose_hidden
  Linear modulation;          // pose_hidden -> 6C
  Attention attn;
  Ffn ffn;
  float norm_eps = 1e-6f;  // LayerNorm without affine
};

// Pose-free twin of CCSA: o1 = norm1(attn(x) + x); o2 = norm2(ffn(o1) + o1), affine LayerNorms.
struct TemporalAttention {
  Attention attn;
  Ffn ffn;
  LayerNorm norm1, norm2;
};

// The temporal block of a layer: exactly one of the two is used (`pose_conditioned`).
struct TemporalBlock {
  bool pose_conditioned = true;  // true: ccsa; false: temporal_attn
  Ccsa ccsa;
  TemporalAttention temporal_attn;
};

// Encoder layers run spatio (hsta) then temporal; decoder layers temporal then spatio.
struct WorldLayer {
  Hsta hsta;
  TemporalBlock temporal;
};

struct TokenizerGraph {
  std::array<int, 3> grid{60, 60, 36};  // (X, Y, Z)
  int num_classes = 12;
  int unknown_label = 255;
  int class_embed_dim = 0;    // D
  int decoder_voxel_dim = 0;  // D'
  int codebook_size = 512, code_dim = 64;
  std::array<int, 2> token_hw{30, 30};

  TensorView class_embed;  // (num_classes + 1, D); row num_classes = unknown
  // encoder: conv_in -> res_full[] -> down -> res_half[] -> norm_out -> SiLU -> conv_out = z_e
  Conv2d enc_conv_in;
  std::vector<ResBlock2d> enc_res_full;
  Conv2d enc_down;  // stride 2
  std::vector<ResBlock2d> enc_res_half;
  GroupNorm enc_norm_out;
  Conv2d enc_conv_out;    // 1x1 to code_dim
  TensorView codebook;    // (codebook_size, code_dim): nearest by squared L2, lowest index on ties
  TensorView code_norms;  // (codebook_size): precomputed |e_k|^2 (converter)
  // decoder: conv_in -> res_half[] -> nearest 2x -> up -> res_full[] -> norm_out -> SiLU
  //          -> conv_out (36 * D' channels, channel = z * D' + d) -> classifier per voxel
  Conv2d dec_conv_in;
  std::vector<ResBlock2d> dec_res_half;
  Conv2d dec_up;
  std::vector<ResBlock2d> dec_res_full;
  GroupNorm dec_norm_out;
  Conv2d dec_conv_out;
  Linear classifier;  // D' -> num_classes
};

struct WorldModelGraph {
  std::string variant;  // roboocc | occworld | ccsa-only | hsta-only
  int dim = 0;          // C
  int codebook_size = 512, code_dim = 64;
  int pose_dim = 18;
  std::string pose_encoding;  // "rel_cam_grid_9d_x2"
  int attn_window = 16;       // the history a query attends to (= max history length)
  bool uses_hsta = true, uses_ccsa = true, uses_pose = true;

  // input_embed: token -> proj(codebook[token]); the converter precomputes the (codebook_size, C)
  // table row k = proj(codebook[k]) (same arithmetic, done once).
  TensorView token_table;  // (codebook_size, C)
  std::vector<WorldLayer> encoder;
  std::vector<ResBlock2d> middle;  // per frame, GroupNorm mid_groups
  std::vector<WorldLayer> decoder;
  LayerNorm head_norm;  // affine
  Linear head_proj;     // C -> codebook_size
};

// The geometry-grounded head of variant roboocc-geo (format 1.1; docs/model.md "roboocc-geo").
// Per voxel of the next grid: warp features of the last frame (nearest source code 0..13,
// trilinear code histogram, sub-voxel offset), h = ReLU(proj_in([code_embed[code], histogram,
// offset, token_embed[token class]])), then per block h = ReLU(h + pointwise(depthwise(h))),
// logits = proj_out(h) + prior_scale * one-hot(pose-warp class). Format 1.2 adds a history of
// source frames and a soft prior (below).
struct DepthwiseConv3d {
  int channels = 0, kernel = 3, dilation = 1;
  TensorView weight;  // (channels, 1, k, k, k), axes (x, y, z)
};

struct GeoBlock {
  DepthwiseConv3d depthwise;
  Linear pointwise;  // (C, C)
};

struct GeoHeadGraph {
  static constexpr int kNumCodes = 14;  // 0..11 classes, 12 unknown source, 13 outside
  int hidden = 0, embed_dim = 0;
  bool token_input = false;
  TensorView code_embed;   // (kNumCodes, E)
  TensorView token_embed;  // (num_classes, E), token_input only
  Linear proj_in;          // (C, E + kNumCodes + 3 [+ E])
  std::vector<GeoBlock> blocks;
  Linear proj_out;  // (num_classes, C)
  float prior_scale = 0.0f;
  // Format 1.2 (the defaults are format 1.1's head): the warp's sources are the last `history`
  // frames, their histograms averaged; the prior is a one-hot of the nearest source's class or
  // (soft) the averaged class histogram with its empty share scaled by empty_scale; with
  // head_unknown_only the head's logits decide only where no source is known; a rollout feeds
  // its forecasts back (history 1) or fuses the observed frames at every step.
  enum class Prior { kNearest = 0, kSoft = 1 };
  static constexpr int kMaxHistory = occwm::kMaxHistory;  // sessions size their sources by it
  int history = 1;
  Prior prior = Prior::kNearest;
  float empty_scale = 1.0f;
  bool head_unknown_only = false;
  bool rollout_feedback = true;
  // True when the head uses anything of format 1.2.
  bool uses_format_1_2() const noexcept {
    return history != 1 || prior != Prior::kNearest || empty_scale != 1.0f || head_unknown_only ||
           !rollout_feedback;
  }
};

// The aligned world model (variant roboocc-aligned, format 1.3; docs/model.md
// "roboocc-aligned"). Each step: the last `history` observed frames warped into the next grid
// give per voxel the vote's and the newest frame's code histograms (K classes, unknown,
// outside); pooled pool x pool in x, y they are the cell features [vote, newest] x codes x z,
// embedded by `embed` into the world model's stream (instead of a token table). The world
// model's output cells, after head_norm, are decoded by `unpool` to pool^2 Z K logits per cell
// and finished per voxel: logits = unpool + prior_scale * log(p + prior_eps) (+ the fusion
// MLP), p the vote's classes with the empty share scaled by empty_scale (over the vote's class
// mass m with prior_known); with gate_power > 0 (format 1.4) logits = prior_scale * log(...) +
// (1 - m)^gate_power (unpool (+ fusion)). The model has no tokenizer: TokenizerGraph then holds
// only its grid, classes and unknown label.
struct AlignedGraph {
  static constexpr int kMaxHistory = occwm::kMaxHistory;
  static constexpr int kMaxClasses = occwm::kMaxClasses;
  static constexpr int kMaxFusion = 64;
  static constexpr float kMaxGatePower = 8.0f;
  int num_classes = 13;
  int pool = 2, history = 16;
  float empty_scale = 0.8f, prior_eps = 0.01f;
  bool prior_known = false;
  Linear embed;   // (C, 2 (K + 2) Z)
  Linear unpool;  // (pool^2 Z K, C)
  float prior_scale = 0.0f;
  float gate_power = 0.0f;  // 0: no residual gate (format 1.3)
  bool has_fusion = false;
  Linear fusion_in;   // (H, 2 K [+ 1])
  Linear fusion_out;  // (K, H)
  // Voxel context on the fusion's hidden layer (the geometry head's block, H channels):
  // h = ReLU(h + pointwise(depthwise(h))) per block, before fusion_out.
  std::vector<GeoBlock> fusion_blocks;
};

// A loaded, verified model. Immutable after loading.
struct ModelGraph {
  ModelInfo info;
  bool has_tokenizer = true;  // false with an aligned head (its grid and classes only)
  TokenizerGraph tokenizer;
  bool has_world_model = false;
  WorldModelGraph world;
  bool has_geo_head = false;  // roboocc-geo (needs the world model)
  GeoHeadGraph geo;
  bool has_aligned = false;  // roboocc-aligned (needs the world model, has no tokenizer)
  AlignedGraph aligned;
  std::shared_ptr<const void> storage;  // owns the bytes every TensorView points into
};

}  // namespace occwm
