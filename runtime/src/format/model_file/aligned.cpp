// The aligned world model's block (variant roboocc-aligned, format 1.3): its grid and classes
// (the model has no tokenizer), the input embedding of the warped history, the voxel head.
#include <cmath>
#include <string>

#include "format/model_file/internal.h"

namespace occwm::detail {

TokenizerGraph read_aligned_grid(GraphReader& r, const fbm::AlignedHead* p) {
  const std::string w = "aligned";
  const auto& a = r.need(p, w);
  TokenizerGraph g;
  const auto* grid = a.grid();
  if (grid == nullptr || grid->size() != 3) r.fail(w, "grid must have 3 values");
  for (flatbuffers::uoffset_t i = 0; i < 3; ++i)
    g.grid[i] = r.in_range(w, "grid", grid->Get(i), 1, kMaxGridDim);
  if (std::int64_t{g.grid[0]} * g.grid[1] * g.grid[2] > (std::int64_t{1} << 26))
    r.fail(w, "grid has too many voxels");
  g.num_classes = r.in_range(w, "num_classes", a.num_classes(), 2, AlignedGraph::kMaxClasses);
  g.unknown_label = r.in_range(w, "unknown_label", a.unknown_label(), g.num_classes, 255);
  const int pool = r.in_range(w, "pool", a.pool(), 1, 16);
  if (g.grid[0] % pool != 0 || g.grid[1] % pool != 0)
    r.fail(w, "grid X and Y must be multiples of pool " + std::to_string(pool));
  g.token_hw = {g.grid[0] / pool, g.grid[1] / pool};
  g.codebook_size = 0;  // no tokens
  g.code_dim = 0;
  return g;
}

AlignedGraph read_aligned_head(GraphReader& r, const fbm::AlignedHead* p,
                               const TokenizerGraph& grid, int dim) {
  const std::string w = "aligned";
  const auto& a = r.need(p, w);
  AlignedGraph o;
  o.num_classes = grid.num_classes;
  o.pool = grid.grid[0] / grid.token_hw[0];
  o.history = r.in_range(w, "history", a.history(), 1, AlignedGraph::kMaxHistory);
  o.empty_scale = a.empty_scale();
  if (!(o.empty_scale > 0.0f && o.empty_scale <= 1.0f))
    r.fail(w, "empty_scale " + std::to_string(o.empty_scale) + " is outside (0, 1]");
  o.prior_eps = a.prior_eps();
  if (!(o.prior_eps > 0.0f && o.prior_eps <= 1.0f))
    r.fail(w, "prior_eps " + std::to_string(o.prior_eps) + " is outside (0, 1]");
  o.prior_known = a.prior_known();
  const int k = o.num_classes, z = grid.grid[2];
  const std::int64_t features = 2 * std::int64_t{k + 2} * z;
  const std::int64_t per_cell = std::int64_t{o.pool} * o.pool * z * k;
  r.in_range(w, "2 (K + 2) Z features", features, 1, kMaxChannels);
  r.in_range(w, "pool^2 Z K outputs", per_cell, 1, kMaxChannels);
  o.embed = read_linear(r, a.embed(), w + ".embed", static_cast<int>(features), dim);
  o.unpool = read_linear(r, a.unpool(), w + ".unpool", dim, static_cast<int>(per_cell));
  const TensorView s = r.tensor(w, "prior_scale", a.prior_scale(), {1});
  o.prior_scale = s.data[0];
  if (!std::isfinite(o.prior_scale)) r.fail(w, "prior_scale is not finite");
  o.gate_power = a.gate_power();
  if (!(o.gate_power >= 0.0f && o.gate_power <= AlignedGraph::kMaxGatePower))
    r.fail(w, "gate_power " + std::to_string(o.gate_power) + " is outside [0, 8]");
  o.has_fusion = a.fusion_in() != nullptr || a.fusion_out() != nullptr;
  if (o.has_fusion) {
    const int in = 2 * k + (o.prior_known ? 1 : 0);
    const auto* fi = a.fusion_in();
    if (fi == nullptr || a.fusion_out() == nullptr)
      r.fail(w, "fusion_in and fusion_out come together");
    const int hidden = r.in_range(w + ".fusion_in", "out_features", fi->out_features(), 1,
                                  AlignedGraph::kMaxFusion);
    o.fusion_in = read_linear(r, fi, w + ".fusion_in", in, hidden);
    o.fusion_out = read_linear(r, a.fusion_out(), w + ".fusion_out", hidden, k);
    const auto* blocks = a.fusion_blocks();
    const int n = blocks == nullptr ? 0 : static_cast<int>(blocks->size());
    r.in_range(w, "fusion_blocks", n, 0, 8);
    for (int i = 0; i < n; ++i) {
      const std::string bw = w + ".fusion_blocks." + std::to_string(i);
      const auto& b = r.need(blocks->Get(static_cast<flatbuffers::uoffset_t>(i)), bw);
      GeoBlock gb;
      gb.depthwise = read_depthwise(r, b.depthwise(), bw + ".depthwise", hidden);
      gb.pointwise = read_linear(r, b.pointwise(), bw + ".pointwise", hidden, hidden);
      o.fusion_blocks.push_back(std::move(gb));
    }
  } else if (a.fusion_blocks() != nullptr && a.fusion_blocks()->size() > 0) {
    r.fail(w, "fusion_blocks need the fusion MLP (fusion_in, fusion_out)");
  }
  return o;
}

}  // namespace occwm::detail
