// Plain reference implementations of every kernel: direct loops over unpadded channels-last
// images with double accumulation, written for clarity only. Tests compare the optimised
// kernels (gemm.h, ops.h) and the engine against these; nothing on the step path uses them.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace occwm::kernels::ref {

// An unpadded channels-last image: (x, y, c) at v[(x * w + y) * c + c].
struct Image {
  int h = 0, w = 0, c = 0;
  std::vector<float> v;
  Image() = default;
  Image(int h_, int w_, int c_) : h(h_), w(w_), c(c_), v(static_cast<std::size_t>(h_) * w_ * c_) {}
  float& at(int x, int y, int ch) { return v[(static_cast<std::size_t>(x) * w + y) * c + ch]; }
  [[nodiscard]] float at(int x, int y, int ch) const {
    return v[(static_cast<std::size_t>(x) * w + y) * c + ch];
  }
};

// weight (cout, cin, k, k), zero padding `pad`, stride `stride`.
Image conv2d(const Image& in, const float* weight, const float* bias, int cout, int k, int stride,
             int pad);
// frames: the kt inputs oldest first (zeros for frames before the start); weight
// (cout, cin, kt, kx, ky), tap kt-1 on the newest frame; 'same' zero padding in space.
Image causal_conv3d(const std::vector<Image>& frames, const float* weight, const float* bias,
                    int cout, int kt, int kx, int ky);
// y[r] = W x[r] + b, W (out, in).
std::vector<float> linear(const std::vector<float>& x, int in, const float* weight,
                          const float* bias, int out);
Image group_norm(const Image& in, int groups, float eps, const float* gamma, const float* beta);
void silu(std::vector<float>& x);
void relu(std::vector<float>& x);
// LN(alpha * x + res) * mul + add per row of `channels` (nullptr alpha/res/add: 1/0/0).
std::vector<float> residual_layer_norm(const std::vector<float>& x, int channels,
                                       const float* alpha, const float* res, float eps,
                                       const float* mul, const float* add);
// One query frame per cell against frames 0..n-1 (oldest first), ALiBi distance n-1-j.
std::vector<float> attention(const std::vector<float>& q,
                             const std::vector<std::vector<float>>& keys,
                             const std::vector<std::vector<float>>& values, int cells, int heads,
                             int head_dim, const float* slopes);
std::vector<float> embedding(const std::vector<std::int32_t>& rows, const float* table, int dim);
// Squared L2 nearest code of each row of z ([n][dim]), lowest index on ties.
std::vector<std::int32_t> nearest_code(const std::vector<float>& z, int dim, const float* codebook,
                                       int codes);
Image upsample2x(const Image& in);
std::vector<std::int32_t> argmax_rows(const std::vector<float>& x, int n);
std::vector<float> softmax_rows(const std::vector<float>& x, int n);

}  // namespace occwm::kernels::ref
