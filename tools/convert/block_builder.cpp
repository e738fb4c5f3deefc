// The generic blocks: Linear, Conv2d, GroupNorm, LayerNorm, ResBlock2d, written from their
// descriptions (occwm/block_description.h) with the hyperparameters the graph gives.
#include "block_builder.h"

#include "description_writer.h"

#include <vector>

namespace occwm::convert {

Offset<fbm::Linear> BlockBuilder::linear(const std::string& name, int in, int out) {
  Linear o;
  return write<fbm::Linear>(name, o, in, out);
}

Offset<fbm::Linear> BlockBuilder::pointwise_conv3d(const std::string& name, int in, int out) {
  // Not a described block: the export's 5-d conv weight is stored as the Linear it is.
  const int w = copy(name + ".weight", {out, in, 1, 1, 1}, {out, in});
  const int bias = copy(name + ".bias", {out});
  return fbm::CreateLinear(fb_, in, out, w, bias);
}

Offset<fbm::Conv2d> BlockBuilder::conv2d(const std::string& name, int in, int out, int kernel,
                                         int stride, int pad) {
  Conv2d o;
  o.kernel = kernel;
  o.stride = stride;
  o.pad = pad;
  return write<fbm::Conv2d>(name, o, in, out, stride);
}

Offset<fbm::GroupNorm> BlockBuilder::group_norm(const std::string& name, int channels, int groups,
                                                float eps) {
  GroupNorm o;
  o.groups = groups;
  o.eps = eps;
  return write<fbm::GroupNorm>(name, o, channels);
}

Offset<fbm::LayerNorm> BlockBuilder::layer_norm(const std::string& name, int channels, float eps,
                                                bool affine) {
  LayerNorm o;
  o.eps = eps;
  o.affine = affine;
  return write<fbm::LayerNorm>(name, o, channels, affine);
}

Offset<fbm::ResBlock2d> BlockBuilder::res_block(const std::string& name, int channels, int groups,
                                                float eps) {
  ResBlock2d o;
  for (GroupNorm* n : {&o.norm1, &o.norm2}) {
    n->groups = groups;
    n->eps = eps;
  }
  for (Conv2d* c : {&o.conv1, &o.conv2}) {
    c->kernel = 3;
    c->stride = 1;
    c->pad = 1;
  }
  return write<fbm::ResBlock2d>(name, o, channels);
}

OffsetVector<fbm::ResBlock2d> BlockBuilder::res_blocks(const std::string& prefix, int count,
                                                       int channels, int groups, float eps) {
  std::vector<Offset<fbm::ResBlock2d>> blocks;
  for (int i = 0; i < count; ++i) {
    blocks.push_back(res_block(prefix + "." + std::to_string(i), channels, groups, eps));
  }
  return fb_.CreateVector(blocks);
}

}  // namespace occwm::convert
