// The roboocc-aligned block from its config and the world model's tensors
// (occwm/model/aligned.py, docs/model.md "roboocc-aligned"): embed.*, unpool.*, prior_scale,
// fuse_in.* / fuse_out.* (the per-voxel fusion MLP, when fusion_hidden > 0), fuse_convs.<i>.weight
// (depthwise 3x3x3) and fuse_points.<i>.* (pointwise) of its voxel-context blocks.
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
  std::vector<Offset<fbm::GeoBlock>> blocks;
  if (c.fusion_hidden > 0) {
    const int h = c.fusion_hidden;
    fin = b.linear("fuse_in", 2 * k + (c.prior_known ? 1 : 0), h);
    for (std::size_t i = 0; i < c.fusion_dilations.size(); ++i) {
      const std::string n = std::to_string(i);
      const int w = b.copy("fuse_convs." + n + ".weight", {h, 1, 3, 3, 3});
      const auto dw = fbm::CreateDepthwiseConv3d(fb, h, 3, c.fusion_dilations[i], w);
      const auto pw = b.linear("fuse_points." + n, h, h);
      blocks.push_back(fbm::CreateGeoBlock(fb, dw, pw));
    }
    fout = b.linear("fuse_out", h, k);
  }
  const auto blocks_v = blocks.empty() ? 0 : fb.CreateVector(blocks);
  const std::vector<int> grid(c.grid.begin(), c.grid.end());
  const auto grid_v = fb.CreateVector(grid);
  return fbm::CreateAlignedHead(fb, grid_v, k, unknown_label, c.pool, c.history,
                                static_cast<float>(c.empty_scale), static_cast<float>(c.prior_eps),
                                c.prior_known, embed, unpool, prior, fin, fout, blocks_v,
                                static_cast<float>(c.gate_power));
}

}  // namespace occwm::convert
