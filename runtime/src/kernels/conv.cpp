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

namespace {

// bf16 sessions (Exec::bf16_scratch): the kt input frames rounded to bf16 once, frame t at
// scratch + t * span; false (nothing done) where the bf16 GEMM would not run or the scratch is
// too small. `reads`: how many taps read each value; a 1x1 conv (also a causal one: its time
// taps read different frames) reads each once, so it gains nothing from this.
bool round_frames(const PackedMatrix& w, const FeatureMap* frames, int kt, int reads,
                  const Exec& e) noexcept {
  if (!e.bf16 || e.bf16_scratch == nullptr || w.bf16 == nullptr || reads <= 1) return false;
  const int len = frames[0].channels;
  if (len % 2 != 0 || len > kMaxBf16SegLen) return false;  // bf16_applies
  const long span = frames[0].span_floats();
  if (span * kt > e.bf16_scratch_len) return false;
  for (int t = 0; t < kt; ++t) round_to_bf16(frames[t].data, span, e.bf16_scratch + t * span, e);
  return true;
}

// The rounded copy's pointer for a segment of frame t (seg = frames[t].data + offset).
const std::uint16_t* rounded(const FeatureMap* frames, int t, const float* seg,
                             const Exec& e) noexcept {
  return e.bf16_scratch + t * frames[0].span_floats() + (seg - frames[t].data);
}

}  // namespace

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
  const std::uint16_t* seg16[kMaxSegments];
  const bool pre = round_frames(w, frames, kt, kx * ky, exec);
  if (pre)
    for (int i = 0; i < s; ++i) seg16[i] = rounded(frames, i / (kx * ky), seg[i], exec);
  GemmCall c;
  c.seg16 = pre ? seg16 : nullptr;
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

std::array<PackedWeights, 4> pack_upsample_conv(std::span<const float> weight,
                                                std::span<const float> bias, int cout, int cin) {
  if (weight.size() != static_cast<size_t>(cout) * cin * 9)
    throw std::invalid_argument("pack_upsample_conv: weight size mismatch");
  // along one axis, the 3x3 taps each 2x2 tap of parity p takes: {begin, end}
  constexpr int kFrom[2][2][2] = {{{0, 1}, {1, 3}}, {{0, 2}, {2, 3}}};
  std::array<PackedWeights, 4> out;
  std::vector<float> w2(static_cast<size_t>(cout) * cin * 4);
  for (int p = 0; p < 2; ++p)
    for (int q = 0; q < 2; ++q) {
      for (int o = 0; o < cout; ++o)
        for (int i = 0; i < cin; ++i)
          for (int a = 0; a < 2; ++a)
            for (int b = 0; b < 2; ++b) {
              double sum = 0.0;
              for (int dx = kFrom[p][a][0]; dx < kFrom[p][a][1]; ++dx)
                for (int dy = kFrom[q][b][0]; dy < kFrom[q][b][1]; ++dy)
                  sum += static_cast<double>(
                      weight[((static_cast<size_t>(o) * cin + i) * 3 + dx) * 3 + dy]);
              w2[((static_cast<size_t>(o) * cin + i) * 2 + a) * 2 + b] = static_cast<float>(sum);
            }
      out[static_cast<size_t>(2 * p + q)] = pack_conv(w2, bias, cout, cin, 1, 2, 2);
    }
  return out;
}

void upsample_conv(const std::array<PackedWeights, 4>& w, const FeatureMap& in,
                   const FeatureMap& out, Act act, const Exec& exec) noexcept {
  const long ipw = in.padded_w(), opw = out.padded_w();
  // each low-res value is read by 4 taps of 4 parities: rounded to bf16 once for all
  const bool pre = round_frames(w[0].view(), &in, 1, 16, exec);
  for (int p = 0; p < 2; ++p)
    for (int q = 0; q < 2; ++q) {
      // tap (a, b) of parity (p, q) reads low-res pixel (x + a + p - 1, y + b + q - 1)
      const float* seg[4];
      for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b)
          seg[2 * a + b] = in.data + ((a + p) * ipw + (b + q)) * in.stride;
      const std::uint16_t* seg16[4];
      for (int i = 0; i < 4; ++i) seg16[i] = pre ? rounded(&in, 0, seg[i], exec) : nullptr;
      const PackedMatrix m = w[static_cast<size_t>(2 * p + q)].view();
      GemmCall c;
      c.seg16 = pre ? seg16 : nullptr;
      c.m = in.h * in.w;
      c.seg = seg;
      c.nseg = 4;
      c.seg_len = in.channels;
      c.a = Rows::conv_input(in, in.w, 1, 1);
      c.b = &m;
      // output pixel (2x + p, 2y + q): every other pixel of every other row
      c.out = out.data + (p * opw + q) * out.stride;
      c.o = {out.stride, in.w, 2, static_cast<int>(opw), out.pad};
      c.act = act;
      gemm(c, exec);
    }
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
