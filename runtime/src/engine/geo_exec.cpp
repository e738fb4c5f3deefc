#include "engine/geo_exec.h"

#include <utility>

#include "engine/pose.h"

namespace occwm::engine {

kernels::GeoWarp geo_warp(const FramePose& from, const FramePose& to, float voxel_size) noexcept {
  // m = inv(G_from) G_to, then q = R c + t / s in voxel units.
  double m[16];
  relative_transform(from.grid_to_world, to.grid_to_world, m);
  kernels::GeoWarp w;
  const double vs = static_cast<double>(voxel_size);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) w.r[i][j] = m[i * 4 + j];
    w.t[i] = m[i * 4 + 3] / vs;
  }
  return w;
}

float* run_separable_blocks(const std::vector<GeoBlockP>& blocks, float* h, float* next, float* u,
                            int nx, int ny, int nz, int c, long frame, const Exec& e,
                            BlockTrace* trace) noexcept {
  const int voxels = nx * ny * nz, row = nz * c;
  for (const GeoBlockP& blk : blocks) {
    kernels::depthwise3d(h, nx, ny, nz, c, blk.dw.data(), blk.k, blk.dilation, u, e);
    // h' = ReLU(h + W u + b)
    kernels::linear(blk.pw.view(), voxels, u, c, next, c, kernels::Act::kRelu, e, h, c);
    std::swap(h, next);
    trace_map(trace, blk.name.c_str(), true, frame, {h, nx, ny, 0, row, row});
  }
  return h;
}

void run_geo_head(const GeoP& g, const TokenizerP& t, const GeoBufs& b,
                  const kernels::GeoSource* sources, int count, const std::uint8_t* token_class,
                  std::uint8_t* labels, float* probs, long frame, const Exec& e,
                  BlockTrace* trace) noexcept {
  const int c = g.channels, voxels = t.gx * t.gy * t.gz;
  const int row = t.gz * c;  // one (x, y) column of voxels, z-major
  kernels::GeoEmbedTables tab;
  tab.channels = c;
  tab.code_tab = g.code_tab.data();
  tab.hist_tab = g.hist_tab.data();
  tab.off_w = g.off_w.data();
  tab.tok_tab = g.token_input ? g.tok_tab.data() : nullptr;
  const std::uint8_t* tok = g.token_input ? token_class : nullptr;
  if (g.history_path()) {
    kernels::geo_embed_history(sources, count, t.gx, t.gy, t.gz, t.unknown_label, tab, tok,
                               g.classes, g.empty_scale, b.code, b.prior, b.h0, e);
  } else {
    kernels::geo_embed(sources[0].labels, t.gx, t.gy, t.gz, t.unknown_label, sources[0].warp, tab,
                       tok, b.code, b.h0, e);
  }
  trace_map(trace, "geo_head.proj_in", true, frame, {b.h0, t.gx, t.gy, 0, row, row});
  float* h = run_separable_blocks(g.blocks, b.h0, b.h1, b.u, t.gx, t.gy, t.gz, c, frame, e, trace);
  float* logits = b.u;
  kernels::linear(g.proj_out.view(), voxels, h, c, logits, g.classes, kernels::Act::kNone, e);
  if (g.history_path()) {
    kernels::geo_finish_history(voxels, g.classes, b.code, b.prior, g.soft_prior, g.unknown_only,
                                g.prior_scale, logits, labels, e);
  } else {
    kernels::geo_finish(voxels, g.classes, b.code, g.prior_scale, logits, labels, e);
  }
  if (probs != nullptr) kernels::softmax_rows(voxels, g.classes, logits, probs, e);
  const int lrow = t.gz * g.classes;
  trace_map(trace, "geo_head.logits", true, frame, {logits, t.gx, t.gy, 0, lrow, lrow});
}

}  // namespace occwm::engine
