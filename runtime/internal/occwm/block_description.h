#pragma once
// A graph block described once: for each block its fields in the file (schema/occwm.fbs), the
// in-memory block (model_graph.h) they fill, the bounds and widths they are checked against and
// the exported tensors they take. Three visitors walk the same description:
//   - desc::Reader (format/model_file/description_reader.h): the model file -> the block, every
//     field checked, an error that names the block and field;
//   - desc::Writer (tools/convert/description_writer.h): the block -> the model file, tensors
//     taken from the export by name; the same checks as the reader's, so the converter cannot
//     write what the loader refuses;
//   - the inspector's JsonVisitor (tools/cli/inspect_graph.cpp): the block -> `occwm inspect
//     --graph`.
// A description is a function template `describe(V& v, Block& o, context...)`; the visitor's
// calls are (docs/adding-a-block.md):
//   v.integer(F, x, lo, hi)            an int field in [lo, hi]
//   v.width(F, x, expected, why)       a channel count that must equal what the graph implies
//                                      (expected < 0: any); the writer writes `expected`
//   v.expect(F, x, expected, why)      a field already read that must equal `expected`
//   v.real(F, x) / v.eps(F, x)         a float field / a positive finite epsilon
//   v.flag(F, x)                       a bool field
//   v.ints(F, std::array<int, N>&, lo, hi)  a list of exactly N ints
//   v.tensor(F, view, shape, export)   a float32 tensor with exactly `shape`
//   v.scalar(F, x, export)             a (1) tensor read as a finite number
//   v.values(F, vector, shape, export) a small tensor read into values
//   v.no_tensor(F)                     true when the tensor field is absent
//   v.present(F, x)                    whether an optional child table is there (x set / read)
//   v.child(F, block, export, ctx...)  a child table, described by its own `describe`
//   v.children(F, vector, lo, hi, fn)  a list of child tables; fn(v', block, i) describes one
//   v.check(ok, what)                  a rule across fields
// F is OCCWM_FIELD(Table, field) (OCCWM_FIELD_AS names a child differently in messages): the schema
// field's name, accessor and builder method, so a field that is not in the schema does not compile.
// `export` names the tensor in the export (docs/export-format.md), relative to the enclosing
// block's export name.
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <type_traits>
#include <vector>

#include "occwm/model_graph.h"
#include "occwm_generated.h"

namespace occwm::desc {

namespace fbm = occwm::fbs::model;

// Bounds that keep a hostile file from asking for absurd sizes; generous for real models.
inline constexpr int kMaxChannels = 1 << 16;
inline constexpr int kMaxKernel = 31;
inline constexpr int kMaxGridDim = 1024;
inline constexpr int kMaxDepthwiseKernel = 7;
inline constexpr int kMaxDilation = 8;
inline constexpr int kMaxFusionBlocks = 8;
inline constexpr int kMaxPool = 16;  // voxels per cell side of an aligned model
inline constexpr int kMaxTemporalKernel = 64;
inline constexpr int kMaxHeads = 256;
inline constexpr int kMaxWindow = 4096;

// One field of a schema table: its name, its accessor on the table, its builder's add method;
// `path` names a child table in messages ("hsta.long" for the field long_branch).
template <auto Get, auto Add>
struct Field {
  const char* name;
  const char* path = name;
};

#define OCCWM_FIELD(Table, field)                                           \
  ::occwm::desc::Field<&::occwm::fbs::model::Table::field,                  \
                       &::occwm::fbs::model::Table##Builder::add_##field> { \
#field                                                                  \
  }
// A child table field shown in messages as `path`.
#define OCCWM_FIELD_AS(Table, field, path)                                  \
  ::occwm::desc::Field<&::occwm::fbs::model::Table::field,                  \
                       &::occwm::fbs::model::Table##Builder::add_##field> { \
#field, path                                                            \
  }

// The table a child field's accessor returns (`const T* (Table::*)() const` -> T), and the
// element table of a vector-of-tables field: what the visitors recurse into.
template <typename Getter>
struct Returned;
template <typename R, typename C>
struct Returned<R (C::*)() const> {
  using type = std::remove_const_t<std::remove_pointer_t<R>>;
};
template <auto Get>
using ChildTable = typename Returned<decltype(Get)>::type;

template <typename V>
struct VectorElementOf;
template <typename T>
struct VectorElementOf<flatbuffers::Vector<flatbuffers::Offset<T>>> {
  using type = T;
};
template <typename V>
using VectorElement = typename VectorElementOf<V>::type;

// An export name below `prefix` ("" at a part's root).
inline std::string join(const std::string& prefix, const std::string& name) {
  return prefix.empty() ? name : prefix + "." + name;
}

}  // namespace occwm::desc

namespace occwm {

// ---- generic blocks -------------------------------------------------------------------------

template <typename V>
void describe(V& v, Linear& o, int in, int out) {
  v.width(OCCWM_FIELD(Linear, in_features), o.in, in, "the width of its input");
  v.width(OCCWM_FIELD(Linear, out_features), o.out, out, "the width its output feeds");
  v.tensor(OCCWM_FIELD(Linear, weight), o.weight, {o.out, o.in}, "weight");
  v.tensor(OCCWM_FIELD(Linear, bias), o.bias, {o.out}, "bias");
}

template <typename V>
void describe(V& v, Conv2d& o, int in, int out, int stride) {
  v.width(OCCWM_FIELD(Conv2d, in_channels), o.in, in, "the width of its input");
  v.width(OCCWM_FIELD(Conv2d, out_channels), o.out, out, "the width its output feeds");
  v.integer(OCCWM_FIELD(Conv2d, kernel), o.kernel, 1, desc::kMaxKernel);
  v.check(o.kernel % 2 == 1, "kernel = " + std::to_string(o.kernel) + " is not odd");
  v.integer(OCCWM_FIELD(Conv2d, stride), o.stride, 1, 8);
  v.expect(OCCWM_FIELD(Conv2d, stride), o.stride, stride, "the resolution of this stage");
  v.integer(OCCWM_FIELD(Conv2d, pad), o.pad, 0, desc::kMaxKernel);
  v.expect(OCCWM_FIELD(Conv2d, pad), o.pad, o.kernel / 2, "'same' padding of its kernel");
  v.tensor(OCCWM_FIELD(Conv2d, weight), o.weight, {o.out, o.in, o.kernel, o.kernel}, "weight");
  v.tensor(OCCWM_FIELD(Conv2d, bias), o.bias, {o.out}, "bias");
}

template <typename V>
void describe(V& v, GroupNorm& o, int channels) {
  v.width(OCCWM_FIELD(GroupNorm, channels), o.channels, channels, "the width of its input");
  v.integer(OCCWM_FIELD(GroupNorm, groups), o.groups, 1, o.channels);
  v.check(o.channels % o.groups == 0,
          "groups = " + std::to_string(o.groups) +
              " does not divide channels = " + std::to_string(o.channels));
  v.eps(OCCWM_FIELD(GroupNorm, eps), o.eps);
  v.tensor(OCCWM_FIELD(GroupNorm, weight), o.weight, {o.channels}, "weight");
  v.tensor(OCCWM_FIELD(GroupNorm, bias), o.bias, {o.channels}, "bias");
}

template <typename V>
void describe(V& v, LayerNorm& o, int channels, bool affine) {
  v.width(OCCWM_FIELD(LayerNorm, channels), o.channels, channels, "the width of its input");
  v.eps(OCCWM_FIELD(LayerNorm, eps), o.eps);
  v.flag(OCCWM_FIELD(LayerNorm, affine), o.affine);
  v.check(o.affine == affine, std::string("affine = ") + (o.affine ? "true" : "false") +
                                  ", expected " + (affine ? "true" : "false"));
  if (o.affine) {
    v.tensor(OCCWM_FIELD(LayerNorm, weight), o.weight, {o.channels}, "weight");
    v.tensor(OCCWM_FIELD(LayerNorm, bias), o.bias, {o.channels}, "bias");
  } else {
    const bool none = v.no_tensor(OCCWM_FIELD(LayerNorm, weight));
    v.check(none && v.no_tensor(OCCWM_FIELD(LayerNorm, bias)),
            "a LayerNorm without affine has no weight or bias");
  }
}

template <typename V>
void describe(V& v, ResBlock2d& o, int channels) {
  v.child(OCCWM_FIELD(ResBlock2d, norm1), o.norm1, "norm1", channels);
  v.child(OCCWM_FIELD(ResBlock2d, conv1), o.conv1, "conv1", channels, channels, 1);
  v.child(OCCWM_FIELD(ResBlock2d, norm2), o.norm2, "norm2", channels);
  v.child(OCCWM_FIELD(ResBlock2d, conv2), o.conv2, "conv2", channels, channels, 1);
}

// A depthwise 3D conv of `channels` (the geometry head's and the aligned fusion's blocks).
template <typename V>
void describe(V& v, DepthwiseConv3d& o, int channels) {
  v.width(OCCWM_FIELD(DepthwiseConv3d, channels), o.channels, channels, "the head's hidden width");
  v.integer(OCCWM_FIELD(DepthwiseConv3d, kernel), o.kernel, 1, desc::kMaxDepthwiseKernel);
  v.check(o.kernel % 2 == 1, "kernel " + std::to_string(o.kernel) + " is not odd");
  v.integer(OCCWM_FIELD(DepthwiseConv3d, dilation), o.dilation, 1, desc::kMaxDilation);
  v.tensor(OCCWM_FIELD(DepthwiseConv3d, weight), o.weight,
           {o.channels, 1, o.kernel, o.kernel, o.kernel}, "weight");
}

// h = ReLU(h + pointwise(depthwise(h))); the export names its two parts apart
// (`depthwise_export`.weight, `pointwise_export`.{weight,bias}).
template <typename V>
void describe(V& v, GeoBlock& o, int channels, const std::string& depthwise_export,
              const std::string& pointwise_export) {
  v.child(OCCWM_FIELD(GeoBlock, depthwise), o.depthwise, depthwise_export, channels);
  v.child(OCCWM_FIELD(GeoBlock, pointwise), o.pointwise, pointwise_export, channels, channels);
}

// ---- the world model's blocks (docs/model.md "HSTA", "CCSA") -------------------------------

// The hyperparameters every world-model block is checked against (the WorldModel table's).
struct WorldDims {
  int dim = 0, heads = 1, ffn = 0, pose_dim = 0, pose_hidden = 0, window = 1;
  bool alibi = true;
  float norm_eps = 1e-6f;
};

// Every LayerNorm of the world model and its middle GroupNorms use the model's norm_eps.
template <typename V>
void same_eps(V& v, float eps, const WorldDims& d) {
  v.check(eps == d.norm_eps,
          "eps = " + std::to_string(eps) +
              " differs from the model's norm_eps = " + std::to_string(d.norm_eps));
}

template <typename V>
void describe(V& v, CausalConv3d& o, int channels, bool spatial) {
  v.width(OCCWM_FIELD(CausalConv3d, in_channels), o.in, channels, "the stream width C");
  v.width(OCCWM_FIELD(CausalConv3d, out_channels), o.out, channels, "the stream width C");
  v.ints(OCCWM_FIELD(CausalConv3d, kernel), o.kernel, 1, desc::kMaxTemporalKernel);
  v.check(o.kernel[1] <= desc::kMaxKernel && o.kernel[2] <= desc::kMaxKernel,
          "spatial kernel is larger than " + std::to_string(desc::kMaxKernel));
  v.check(o.kernel[1] % 2 == 1 && o.kernel[2] % 2 == 1, "spatial kernel is not odd");
  v.check(!spatial || o.kernel[0] == 1, "kernel kt = " + std::to_string(o.kernel[0]) +
                                            " in a per-frame spatial block (expected 1)");
  v.tensor(OCCWM_FIELD(CausalConv3d, weight), o.weight,
           {o.out, o.in, o.kernel[0], o.kernel[1], o.kernel[2]}, "weight");
  v.tensor(OCCWM_FIELD(CausalConv3d, bias), o.bias, {o.out}, "bias");
}

// Eval-mode BatchNorm as an affine: the converter computes scale and shift (its rewrites).
template <typename V>
void describe(V& v, ChannelAffine& o, int channels) {
  v.width(OCCWM_FIELD(ChannelAffine, channels), o.channels, channels, "the stream width C");
  v.tensor(OCCWM_FIELD(ChannelAffine, scale), o.scale, {channels}, "scale");
  v.tensor(OCCWM_FIELD(ChannelAffine, shift), o.shift, {channels}, "shift");
  v.eps(OCCWM_FIELD(ChannelAffine, source_eps), o.source_eps);
}

template <typename V>
void describe(V& v, HstaBranch& o, int channels, bool spatial) {
  v.child(OCCWM_FIELD(HstaBranch, norm), o.norm, "norm", channels);
  v.child(OCCWM_FIELD(HstaBranch, conv1), o.conv1, "conv1", channels, spatial);
  v.child(OCCWM_FIELD(HstaBranch, conv2), o.conv2, "conv2", channels, spatial);
}

// HSTA, or its per-frame twin `spatial` (every kt 1) in variants without HSTA.
template <typename V>
void describe(V& v, Hsta& o, int channels, bool uses_hsta) {
  v.flag(OCCWM_FIELD(Hsta, spatial), o.spatial);
  v.check(o.spatial != uses_hsta, std::string("spatial = ") + (o.spatial ? "true" : "false") +
                                      " disagrees with the variant");
  v.child(OCCWM_FIELD_AS(Hsta, long_branch, "long"), o.long_branch, "long", channels, o.spatial);
  v.child(OCCWM_FIELD_AS(Hsta, short_branch, "short"), o.short_branch, "short", channels,
          o.spatial);
  v.child(OCCWM_FIELD(Hsta, fuse), o.fuse, "fuse", 2 * channels, channels);
}

template <typename V>
void describe(V& v, Attention& o, const WorldDims& d) {
  v.width(OCCWM_FIELD(Attention, dim), o.dim, d.dim, "the stream width C");
  v.integer(OCCWM_FIELD(Attention, heads), o.heads, 1, desc::kMaxHeads);
  v.expect(OCCWM_FIELD(Attention, heads), o.heads, d.heads, "the model's num_heads");
  v.width(OCCWM_FIELD(Attention, head_dim), o.head_dim, o.dim / o.heads, "dim / heads");
  v.integer(OCCWM_FIELD(Attention, window), o.window, 1, desc::kMaxWindow);
  v.expect(OCCWM_FIELD(Attention, window), o.window, d.window, "the model's attn_window");
  v.child(OCCWM_FIELD(Attention, q_proj), o.q_proj, "q_proj", o.dim, o.dim);
  v.child(OCCWM_FIELD(Attention, k_proj), o.k_proj, "k_proj", o.dim, o.dim);
  v.child(OCCWM_FIELD(Attention, v_proj), o.v_proj, "v_proj", o.dim, o.dim);
  v.child(OCCWM_FIELD(Attention, out_proj), o.out_proj, "out_proj", o.dim, o.dim);
  v.values(OCCWM_FIELD(Attention, alibi_slopes), o.alibi_slopes, {o.heads}, "alibi_slopes");
  for (float s : o.alibi_slopes) {
    v.check(std::isfinite(s) && s >= 0.0f && s <= 16.0f,
            "alibi slope " + std::to_string(s) + " is not in 0..16");
    v.check(d.alibi || s == 0.0f, "temporal_bias is \"none\" but a slope is not 0");
  }
}

template <typename V>
void describe(V& v, Ffn& o, const WorldDims& d) {
  v.child(OCCWM_FIELD(Ffn, fc1), o.fc1, "fc1", d.dim, d.ffn);
  v.child(OCCWM_FIELD(Ffn, fc2), o.fc2, "fc2", d.ffn, d.dim);
}

// CCSA: the pose MLP (exported as pose_mlp.fc1 / fc2), the modulation, attention and FFN.
template <typename V>
void describe(V& v, Ccsa& o, const WorldDims& d) {
  v.child(OCCWM_FIELD(Ccsa, pose_fc1), o.pose_fc1, "pose_mlp.fc1", d.pose_dim, d.pose_hidden);
  v.child(OCCWM_FIELD(Ccsa, pose_fc2), o.pose_fc2, "pose_mlp.fc2", d.pose_hidden, d.pose_hidden);
  v.child(OCCWM_FIELD(Ccsa, modulation), o.modulation, "modulation", d.pose_hidden, 6 * d.dim);
  v.child(OCCWM_FIELD(Ccsa, attn), o.attn, "attn", d);
  v.child(OCCWM_FIELD(Ccsa, ffn), o.ffn, "ffn", d);
  v.eps(OCCWM_FIELD(Ccsa, norm_eps), o.norm_eps);
  same_eps(v, o.norm_eps, d);
}

// The pose-free twin of CCSA: post-norm with affine LayerNorms.
template <typename V>
void describe(V& v, TemporalAttention& o, const WorldDims& d) {
  v.child(OCCWM_FIELD(TemporalAttention, attn), o.attn, "attn", d);
  v.child(OCCWM_FIELD(TemporalAttention, ffn), o.ffn, "ffn", d);
  v.child(OCCWM_FIELD(TemporalAttention, norm1), o.norm1, "norm1", d.dim, true);
  v.child(OCCWM_FIELD(TemporalAttention, norm2), o.norm2, "norm2", d.dim, true);
  same_eps(v, o.norm1.eps, d);
  same_eps(v, o.norm2.eps, d);
}

// ---- the roboocc-aligned block (format 1.3, the residual gate 1.4) ----------------------------

// Its grid and classes, which stand in for the tokenizer's (an aligned model has none).
template <typename V>
void describe_aligned_grid(V& v, TokenizerGraph& g) {
  v.ints(OCCWM_FIELD(AlignedHead, grid), g.grid, 1, desc::kMaxGridDim);
  v.check(std::int64_t{g.grid[0]} * g.grid[1] * g.grid[2] <= (std::int64_t{1} << 26),
          "grid has too many voxels");
  v.integer(OCCWM_FIELD(AlignedHead, num_classes), g.num_classes, 2, AlignedGraph::kMaxClasses);
  v.integer(OCCWM_FIELD(AlignedHead, unknown_label), g.unknown_label, g.num_classes, 255);
  int pool = g.token_hw[0] > 0 ? g.grid[0] / g.token_hw[0] : 0;
  v.integer(OCCWM_FIELD(AlignedHead, pool), pool, 1, desc::kMaxPool);
  v.check(g.grid[0] % pool == 0 && g.grid[1] % pool == 0,
          "grid X and Y must be multiples of pool " + std::to_string(pool));
  g.token_hw = {g.grid[0] / pool, g.grid[1] / pool};
  g.codebook_size = 0;  // no tokens
  g.code_dim = 0;
}

// The input embedding of the warped history and the voxel head; `grid` is what
// describe_aligned_grid gave, `dim` the world model's width. Its tensors are the world model
// part's: embed.*, unpool.*, prior_scale, fuse_in.*, fuse_out.*, fuse_convs.<i>.weight,
// fuse_points.<i>.*.
template <typename V>
void describe(V& v, AlignedGraph& o, const TokenizerGraph& grid, int dim) {
  o.num_classes = grid.num_classes;
  o.pool = grid.grid[0] / grid.token_hw[0];
  v.integer(OCCWM_FIELD(AlignedHead, history), o.history, 1, AlignedGraph::kMaxHistory);
  v.real(OCCWM_FIELD(AlignedHead, empty_scale), o.empty_scale);
  v.check(o.empty_scale > 0.0f && o.empty_scale <= 1.0f,
          "empty_scale " + std::to_string(o.empty_scale) + " is outside (0, 1]");
  v.real(OCCWM_FIELD(AlignedHead, prior_eps), o.prior_eps);
  v.check(o.prior_eps > 0.0f && o.prior_eps <= 1.0f,
          "prior_eps " + std::to_string(o.prior_eps) + " is outside (0, 1]");
  v.flag(OCCWM_FIELD(AlignedHead, prior_known), o.prior_known);
  const int k = o.num_classes, z = grid.grid[2];
  const std::int64_t features = 2 * std::int64_t{k + 2} * z;
  const std::int64_t per_cell = std::int64_t{o.pool} * o.pool * z * k;
  v.check(features <= desc::kMaxChannels, "2 (K + 2) Z features = " + std::to_string(features) +
                                              " is outside 1.." +
                                              std::to_string(desc::kMaxChannels));
  v.check(per_cell <= desc::kMaxChannels, "pool^2 Z K outputs = " + std::to_string(per_cell) +
                                              " is outside 1.." +
                                              std::to_string(desc::kMaxChannels));
  v.child(OCCWM_FIELD(AlignedHead, embed), o.embed, "embed", static_cast<int>(features), dim);
  v.child(OCCWM_FIELD(AlignedHead, unpool), o.unpool, "unpool", dim, static_cast<int>(per_cell));
  v.scalar(OCCWM_FIELD(AlignedHead, prior_scale), o.prior_scale, "prior_scale");
  v.present(OCCWM_FIELD(AlignedHead, fusion_in), o.has_fusion);
  bool fusion_out = o.has_fusion;
  v.present(OCCWM_FIELD(AlignedHead, fusion_out), fusion_out);
  v.check(o.has_fusion == fusion_out, "fusion_in and fusion_out come together");
  if (o.has_fusion) {
    v.child(OCCWM_FIELD(AlignedHead, fusion_in), o.fusion_in, "fuse_in",
            2 * k + (o.prior_known ? 1 : 0), -1);
    const int hidden = o.fusion_in.out;
    v.check(hidden <= AlignedGraph::kMaxFusion,
            "fusion_in: out_features = " + std::to_string(hidden) + " is outside 1.." +
                std::to_string(AlignedGraph::kMaxFusion));
    v.child(OCCWM_FIELD(AlignedHead, fusion_out), o.fusion_out, "fuse_out", hidden, k);
    v.children(OCCWM_FIELD(AlignedHead, fusion_blocks), o.fusion_blocks, 0, desc::kMaxFusionBlocks,
               [hidden](auto& bv, GeoBlock& b, int i) {
                 const std::string n = std::to_string(i);
                 describe(bv, b, hidden, "fuse_convs." + n, "fuse_points." + n);
               });
  } else {
    v.children(OCCWM_FIELD(AlignedHead, fusion_blocks), o.fusion_blocks, 0, desc::kMaxFusionBlocks,
               [](auto&, GeoBlock&, int) {});
    v.check(o.fusion_blocks.empty(), "fusion_blocks need the fusion MLP (fusion_in, fusion_out)");
  }
  v.real(OCCWM_FIELD(AlignedHead, gate_power), o.gate_power);
  v.check(o.gate_power >= 0.0f && o.gate_power <= AlignedGraph::kMaxGatePower,
          "gate_power " + std::to_string(o.gate_power) + " is outside [0, 8]");
}

}  // namespace occwm
