#include "kernels/conv.h"

#include <stdexcept>
#include <vector>

namespace occwm::kernels {

PackedWeights pack_conv(std::span<const float> weight, std::span<const float> bias, int cout,
                        int cin, int kt, int kx, int ky) {
  const size_t k = static_cast<size_t>(cin) * kt * kx * ky;
  if (weight.size() != k * cout) throw std::invalid_argument("pack_conv: weight size mismatch");
  if (static_cast<long>(kt) * kx * ky > kMaxSegments)
    throw std::invalid_argument("pack_conv: kernel has too many taps");
  std::vector<float> nk(weight.size());
  for (int o = 0; o < cout; ++o)
    for (int i = 0; i < cin; ++i)
      for (int t = 0; t < kt; ++t)
        for (int dx = 0; dx < kx; ++dx)
          for (int dy = 0; dy < ky; ++dy) {
            const size_t src = (((static_cast<size_t>(o) * cin + i) * kt + t) * kx + dx) * ky + dy;
            const size_t seg = (static_cast<size_t>(t) * kx + dx) * ky + dy;
            nk[static_cast<size_t>(o) * k + seg * cin + i] = weight[src];
          }
  return pack_nk(nk, cout, static_cast<int>(k), bias);
}

void conv(const PackedMatrix& w, int kt, int kx, int ky, int stride, int pad,
          const FeatureMap* frames, const FeatureMap& out, const FeatureMap* res, Act act,
          const Exec& exec) noexcept {
  const float* seg[kMaxSegments];
  const FeatureMap& f0 = frames[0];
  const long pw = f0.padded_w();
  int s = 0;
  for (int t = 0; t < kt; ++t)
    for (int dx = 0; dx < kx; ++dx)
      for (int dy = 0; dy < ky; ++dy) seg[s++] = frames[t].data + (dx * pw + dy) * f0.stride;
  GemmCall c;
  c.m = out.h * out.w;
  c.seg = seg;
  c.nseg = s;
  c.seg_len = f0.channels;
  c.a = Rows::conv_input(f0, out.w, stride, pad);
  c.b = &w;
  c.out = out.data;
  c.o = Rows::interior(out);
  if (res) {
    c.res = res->data;
    c.r = Rows::interior(*res);
  }
  c.act = act;
  gemm(c, exec);
}

void linear(const PackedMatrix& w, int rows, const float* x, long x_stride, float* y, long y_stride,
            Act act, const Exec& exec, const float* res, long res_stride) noexcept {
  const float* seg[1] = {x};
  GemmCall c;
  c.m = rows;
  c.seg = seg;
  c.nseg = 1;
  c.seg_len = w.k;
  c.a = Rows::dense(x_stride);
  c.b = &w;
  c.out = y;
  c.o = Rows::dense(y_stride);
  c.res = res;
  c.r = Rows::dense(res_stride);
  c.act = act;
  gemm(c, exec);
}

}  // namespace occwm::kernels
