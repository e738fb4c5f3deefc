// The model as the engine executes it: every conv/linear weight re-packed for the segmented
// GEMM (kernels/gemm.h), plus plain pointers into the ModelGraph's weights for the rest.
// Built once per Model (prepare.cpp), read-only afterwards.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "kernels/aligned.h"
#include "kernels/conv.h"
#include "kernels/label_conv.h"
#include "occwm/model_graph.h"

namespace occwm::engine {

using kernels::PackedWeights;

struct Conv {  // 2D conv (kt = 1) or causal 3D conv, square spatial kernel
  PackedWeights w;
  int cin = 0, cout = 0, kt = 1, k = 1, stride = 1, pad = 0;
};

// A 3x3 conv after a nearest 2x upsampling, as the four 2x2 convs of the output parities
// (kernels::upsample_conv).
struct UpConv {
  std::array<PackedWeights, 4> w;
  int cin = 0, cout = 0;
};

struct GroupNormP {
  int groups = 1;
  float eps = 1e-6f;
  const float* gamma = nullptr;
  const float* beta = nullptr;
};

struct ResBlockP {
  GroupNormP norm1;
  Conv conv1;
  GroupNormP norm2;
  Conv conv2;
  std::string name;  // trace name, e.g. "encoder.res_full.0"
};

struct BranchP {
  const float* scale = nullptr;  // eval BatchNorm as an affine
  const float* shift = nullptr;
  Conv conv1, conv2;
};

struct SpatioP {  // HSTA or its per-frame twin
  BranchP lng, shrt;
  PackedWeights fuse;  // (C, 2C)
  std::string name;
};

struct AttentionP {
  PackedWeights q, k, v, o;
  int heads = 1, head_dim = 0, window = 1;
  std::vector<float> slopes;
};

struct TemporalP {
  bool pose = true;  // CCSA (else pose-free temporal attention)
  AttentionP attn;
  PackedWeights fc1, fc2;
  int ffn = 0;
  // CCSA: pose MLP and modulation (tiny per-frame linears, unpacked)
  const Linear* pose_fc1 = nullptr;
  const Linear* pose_fc2 = nullptr;
  const Linear* modulation = nullptr;
  float eps = 1e-6f;
  // temporal_attn: affine LayerNorms
  const float *n1w = nullptr, *n1b = nullptr, *n2w = nullptr, *n2b = nullptr;
  std::string name, cond_name;
};

struct LayerP {
  SpatioP spatio;
  TemporalP temporal;
  bool temporal_first = false;  // decoder layers
};

struct TokenizerP {
  int gx = 0, gy = 0, gz = 0;  // grid
  int hx = 0, hy = 0;          // token grid
  int embed_dim = 0, voxel_dim = 0, classes = 0, unknown_label = 255;
  int codes = 0, code_dim = 0, c1 = 0, c2 = 0;
  const float* class_embed = nullptr;
  kernels::LabelConv enc_in;  // conv_in with class_embed folded in
  std::vector<ResBlockP> enc_full;
  Conv enc_down;
  std::vector<ResBlockP> enc_half;
  GroupNormP enc_norm;
  Conv enc_out;
  PackedWeights code_dist;  // scores |e_k|^2 - 2 z.e_k: B = -2 E^T, bias = code_norms
  const float* codebook = nullptr;
  Conv dec_in;
  std::vector<ResBlockP> dec_half;
  UpConv dec_up;
  std::vector<ResBlockP> dec_full;
  GroupNormP dec_norm;
  Conv dec_out;
  const float* cls_w = nullptr;
  const float* cls_b = nullptr;
  int max_groups = 1;
};

struct WorldP {
  int dim = 0, codes = 0, pose_dim = 18, window = 1, ffn = 0;
  bool uses_pose = true;
  const float* token_table = nullptr;
  std::vector<LayerP> encoder, decoder;
  std::vector<ResBlockP> middle;
  const float* head_w = nullptr;
  const float* head_b = nullptr;
  float head_eps = 1e-6f;
  PackedWeights head;
  int max_groups = 1;
  int max_pose_hidden = 0;
};

// The roboocc-geo head: the input projection folded into per-code tables, the depthwise
// weights tap-major, the pointwise and output projections packed for the GEMM.
struct GeoBlockP {
  std::vector<float> dw;  // [k^3][C]
  int k = 3, dilation = 1;
  PackedWeights pw;  // (C, C)
  std::string name;  // trace name "geo_head.blocks.<i>"
};

struct GeoP {
  int channels = 0, classes = 0;
  float voxel_size = 0.08f;  // metres: poses are in metres, the warp in voxels
  bool token_input = false;
  std::vector<float> code_tab, hist_tab, off_w, tok_tab;  // see kernels::GeoEmbedTables
  std::vector<GeoBlockP> blocks;
  PackedWeights proj_out;  // (classes, C)
  float prior_scale = 0.0f;
  // format 1.2 (GeoHeadGraph): the history of source frames and the soft prior
  int history = 1;
  bool soft_prior = false, unknown_only = false, rollout_feedback = true;
  float empty_scale = 1.0f;
  // The history kernels (geo_embed_history / geo_finish_history) run this head; format 1.1
  // heads keep the kernels they were measured with.
  bool history_path() const noexcept { return history > 1 || soft_prior || unknown_only; }
};

// The roboocc-aligned input embedding and voxel head (AlignedGraph): the embed and unpool
// linears packed for the GEMM, the fusion MLP's weights in place.
struct AlignedP {
  kernels::AlignedShape shape;  // grid, K, pool
  kernels::AlignedPrior prior;
  int history = 16;
  float voxel_size = 0.08f;
  PackedWeights embed;   // (C, 2 (K + 2) Z)
  PackedWeights unpool;  // (pool^2 Z K, C)
  float prior_scale = 0.0f;
  float gate_power = 0.0f;  // the residual gate (0: none)
  bool has_fusion = false;
  kernels::AlignedFusion fusion;         // the weights in place (the per-voxel reference path)
  PackedWeights fusion_in, fusion_out;   // the same, packed: the engine's GEMMs over the voxels
  std::vector<GeoBlockP> fusion_blocks;  // voxel context on the fusion's hidden layer
};

struct Prepared {
  // false for an aligned model: `tok` then holds only the grid, classes and unknown label.
  bool has_tok = true;
  TokenizerP tok;
  bool has_world = false;
  WorldP world;
  bool has_geo = false;
  GeoP geo;
  bool has_aligned = false;
  AlignedP aligned;

  // SessionParams::world_model unset: whether the forecast needs the world model (a geometry
  // head without token input forecasts from the warp alone).
  [[nodiscard]] bool world_by_default() const noexcept {
    return has_world && !(has_geo && !geo.token_input);
  }
};

// Throws std::invalid_argument when the graph is inconsistent or outside the kernels' limits.
Prepared prepare(const ModelGraph& graph);

}  // namespace occwm::engine
