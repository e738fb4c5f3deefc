// The roboocc-aligned block from its config and the world model's tensors
// (occwm/model/aligned.py, docs/model.md "roboocc-aligned"): the config gives the block's
// hyperparameters, its description (occwm/block_description.h) the table and the tensors it
// takes: embed.*, unpool.*, prior_scale, fuse_in.* / fuse_out.* (the per-voxel fusion MLP, when
// fusion_hidden > 0), fuse_convs.<i>.weight (depthwise 3x3x3) and fuse_points.<i>.* (pointwise)
// of its voxel-context blocks.
#include "block_builder.h"
#include "config.h"
#include "description_writer.h"

namespace occwm::convert {

Offset<fbm::AlignedHead> build_aligned_head(BlockBuilder& b, const AlignedConfig& c, int dim,
                                            int unknown_label) {
  TokenizerGraph grid;
  grid.grid = c.grid;
  grid.num_classes = c.num_classes;
  grid.unknown_label = unknown_label;
  grid.token_hw = {c.pool > 0 ? c.grid[0] / c.pool : 0, c.pool > 0 ? c.grid[1] / c.pool : 0};
  AlignedGraph a;
  a.history = c.history;
  a.empty_scale = static_cast<float>(c.empty_scale);
  a.prior_eps = static_cast<float>(c.prior_eps);
  a.prior_known = c.prior_known;
  a.gate_power = static_cast<float>(c.gate_power);
  a.has_fusion = c.fusion_hidden > 0;
  a.fusion_in.out = c.fusion_hidden;
  for (const int d : c.fusion_dilations) {
    GeoBlock g;
    g.depthwise.kernel = 3;
    g.depthwise.dilation = d;
    a.fusion_blocks.push_back(g);
  }
  desc::WriteContext ctx{b.fb(), b.pool(), b.part(), {}};
  desc::Writer<fbm::AlignedHead> w(ctx, "", "aligned");
  describe_aligned_grid(w, grid);
  describe(w, a, grid, dim);
  return w.finish();
}

}  // namespace occwm::convert
