// Plain reference twins of kernels/geo.h, written for clarity: the warp features computed
// explicitly (nearest code, trilinear code histogram, sub-voxel offset) as the PyTorch reference
// (occwm/model/geo.py) does, and the input projection as one dense product in double.
#pragma once

#include <cstdint>
#include <vector>

#include "kernels/geo.h"

namespace occwm::kernels::ref {

struct GeoFeatures {
  std::vector<std::uint8_t> code;  // voxels
  std::vector<float> hist;         // voxels x 14
  std::vector<float> offset;       // voxels x 3
};

GeoFeatures geo_features(const std::uint8_t* labels, int nx, int ny, int nz, int unknown_label,
                         const GeoWarp& warp);

// The history warp: the features of every source (newest first), their histograms averaged in
// double (as occwm/model/geo.py's fuse_history), code and offset of the newest.
GeoFeatures geo_features_history(const GeoSource* sources, int count, int nx, int ny, int nz,
                                 int unknown_label);

// h = ReLU(W_in [code_embed[code], hist, offset, token_embed[token]] + b): W_in (C, in).
std::vector<float> geo_project(const GeoFeatures& f, const float* code_embed, int embed_dim,
                               const float* token_embed, const std::uint8_t* token_class,
                               const float* w_in, const float* b_in, int channels);

// weight (C, 1, k, k, k) as PyTorch stores it.
std::vector<float> depthwise3d(const std::vector<float>& in, int nx, int ny, int nz, int channels,
                               const float* weight, int k, int dilation);

// logits + prior_scale * one-hot(pose-warp class), then argmax.
std::vector<std::uint8_t> geo_finish(std::vector<float>& logits, int classes,
                                     const std::vector<std::uint8_t>& code, float prior_scale);

// The history head's finish (kernels/geo.h geo_finish_history) from the features: the soft
// prior is the histogram's first `classes` entries with the empty one scaled by empty_scale.
std::vector<std::uint8_t> geo_finish_history(std::vector<float>& logits, int classes,
                                             const GeoFeatures& f, bool soft, float empty_scale,
                                             bool unknown_only, float prior_scale);

}  // namespace occwm::kernels::ref
