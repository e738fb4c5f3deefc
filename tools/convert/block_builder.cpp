// The generic blocks: Linear, Conv2d, GroupNorm, LayerNorm, ResBlock2d.
#include "block_builder.h"

#include <vector>

namespace occwm::convert {

Offset<fbm::Linear> BlockBuilder::linear(const std::string& name, int in, int out) {
  const int w = copy(name + ".weight", {out, in});
  const int bias = copy(name + ".bias", {out});
  return fbm::CreateLinear(fb_, in, out, w, bias);
}

Offset<fbm::Linear> BlockBuilder::pointwise_conv3d(const std::string& name, int in, int out) {
  const int w = copy(name + ".weight", {out, in, 1, 1, 1}, {out, in});
  const int bias = copy(name + ".bias", {out});
  return fbm::CreateLinear(fb_, in, out, w, bias);
}

Offset<fbm::Conv2d> BlockBuilder::conv2d(const std::string& name, int in, int out, int kernel,
                                         int stride, int pad) {
  const int w = copy(name + ".weight", {out, in, kernel, kernel});
  const int bias = copy(name + ".bias", {out});
  return fbm::CreateConv2d(fb_, in, out, kernel, stride, pad, w, bias);
}

Offset<fbm::GroupNorm> BlockBuilder::group_norm(const std::string& name, int channels, int groups,
                                                float eps) {
  const int w = copy(name + ".weight", {channels});
  const int bias = copy(name + ".bias", {channels});
  return fbm::CreateGroupNorm(fb_, channels, groups, eps, w, bias);
}

Offset<fbm::LayerNorm> BlockBuilder::layer_norm(const std::string& name, int channels, float eps,
                                                bool affine) {
  int w = -1, bias = -1;
  if (affine) {
    w = copy(name + ".weight", {channels});
    bias = copy(name + ".bias", {channels});
  }
  return fbm::CreateLayerNorm(fb_, channels, eps, affine, w, bias);
}

Offset<fbm::ResBlock2d> BlockBuilder::res_block(const std::string& name, int channels, int groups,
                                                float eps) {
  const auto norm1 = group_norm(name + ".norm1", channels, groups, eps);
  const auto conv1 = conv2d(name + ".conv1", channels, channels, 3, 1, 1);
  const auto norm2 = group_norm(name + ".norm2", channels, groups, eps);
  const auto conv2 = conv2d(name + ".conv2", channels, channels, 3, 1, 1);
  return fbm::CreateResBlock2d(fb_, norm1, conv1, norm2, conv2);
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
