// The roboocc-aligned block from its config and the world model's tensors
// (occwm/model/aligned.py, docs/model.md "roboocc-aligned"): embed.*, unpool.*, prior_scale,
// fuse_in.* / fuse_out.* (the per-voxel fusion MLP, when fusion_hidden > 0).
#include <vector>

#include "block_builder.h"
#include "config.h"

namespace occwm::convert {

Offset<fbm::AlignedHead> build_aligned_head(BlockBuilder& b, const AlignedConfig& c, int dim,
                                            int unknown_label) {
  auto& fb = b.fb();
  const int k = c.num_classes, z = c.grid[2];
  const auto embed = b.linear("embed", 2 * (k + 2) * z, dim);
  const auto unpool = b.linear("unpool", dim, c.pool * c.pool * z * k);
  const int prior = b.copy("prior_scale", {1});
  Offset<fbm::Linear> fin, fout;
  if (c.fusion_hidden > 0) {
    fin = b.linear("fuse_in", 2 * k + (c.prior_known ? 1 : 0), c.fusion_hidden);
    fout = b.linear("fuse_out", c.fusion_hidden, k);
  }
  const std::vector<int> grid(c.grid.begin(), c.grid.end());
  const auto grid_v = fb.CreateVector(grid);
  return fbm::CreateAlignedHead(fb, grid_v, k, unknown_label, c.pool, c.history,
                                static_cast<float>(c.empty_scale), static_cast<float>(c.prior_eps),
                                c.prior_known, embed, unpool, prior, fin, fout);
}

}  // namespace occwm::convert
