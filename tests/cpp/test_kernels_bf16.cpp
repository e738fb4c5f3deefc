// The bf16 GEMM (AVX512_BF16 where the CPU has it, and its portable twin) against a float64
// reference on bf16-rounded operands; the fp32 fallback where bf16 does not apply.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "kernels/bf16.h"
#include "kernels/conv.h"
#include "kernels/gemm.h"
#include "kernels/isa.h"
#include "test_random.h"

namespace occwm::kernels {
namespace {

using occwm::testing::random_vec;

std::vector<float> rounded(std::vector<float> v) {
  for (float& x : v) x = round_bf16(x);
  return v;
}

double max_rel(const std::vector<float>& a, const std::vector<double>& b) {
  double err = 0.0, scale = 1e-30;
  for (size_t i = 0; i < a.size(); ++i) {
    err = std::max(err, std::abs(static_cast<double>(a[i]) - b[i]));
    scale = std::max(scale, std::abs(b[i]));
  }
  return err / scale;
}

// y = relu(x W^T + b + res) in float64 (x: rows x in, w: out x in).
std::vector<double> linear_f64(const std::vector<float>& x, const std::vector<float>& w,
                               const std::vector<float>& b, const std::vector<float>& res, int rows,
                               int in, int out) {
  std::vector<double> y(static_cast<size_t>(rows) * out);
  for (int r = 0; r < rows; ++r)
    for (int o = 0; o < out; ++o) {
      double s = static_cast<double>(b[o]) + static_cast<double>(res[r * out + o]);
      for (int i = 0; i < in; ++i)
        s += static_cast<double>(x[r * in + i]) * static_cast<double>(w[o * in + i]);
      y[r * out + o] = std::max(s, 0.0);
    }
  return y;
}

// The bf16 kernels this CPU can run: the portable one always, AVX512_BF16 when present.
struct Bf16Exec {
  const char* name;
  Exec exec;
};
std::vector<Bf16Exec> bf16_execs(int threads) {
  std::vector<Bf16Exec> v{{"portable-bf16", {threads, Isa::kPortable, true}}};
  if (isa_supported(Isa::kAvx512) && avx512_bf16_supported())
    v.push_back({"avx512-bf16", {threads, Isa::kAvx512, true}});
  return v;
}

TEST(Bf16, RoundsToNearestEvenAndKeepsSpecials) {
  EXPECT_EQ(to_bf16(1.0f), 0x3F80);
  EXPECT_EQ(from_bf16(0x3F80), 1.0f);
  // 1 + 2^-8 is halfway between 1 and 1 + 2^-7: ties go to the even mantissa (1.0).
  EXPECT_EQ(round_bf16(1.0f + 1.0f / 256), 1.0f);
  EXPECT_EQ(round_bf16(1.0f + 3.0f / 256), 1.0f + 4.0f / 256);  // tie, rounds up to even
  EXPECT_EQ(round_bf16(1.0f + 1.5f / 256), 1.0f + 2.0f / 256);  // above the tie
  EXPECT_EQ(round_bf16(-2.5f), -2.5f);                          // exact
  const float inf = std::numeric_limits<float>::infinity();
  EXPECT_EQ(round_bf16(inf), inf);
  EXPECT_EQ(round_bf16(-inf), -inf);
  EXPECT_TRUE(std::isnan(round_bf16(std::numeric_limits<float>::quiet_NaN())));
  EXPECT_TRUE(std::isnan(round_bf16(std::numeric_limits<float>::signaling_NaN())));
  EXPECT_EQ(round_bf16(std::numeric_limits<float>::max()), inf);  // rounds past the largest bf16
}

TEST(Bf16, PacksACopyOnlyForEvenK) {
  const auto w = random_vec(6 * 8, 1);
  EXPECT_FALSE(pack_nk(w, 6, 8, {}).bf16.empty());
  EXPECT_TRUE(pack_nk(w, 6, 8, {}, false).bf16.empty());
  const auto w7 = random_vec(6 * 7, 1);
  EXPECT_TRUE(pack_nk(w7, 6, 7, {}).bf16.empty());
}

// Linear layers of several shapes (partial panels and row tiles, K blocks, residual, ReLU):
// every bf16 kernel equals the float64 product of the bf16-rounded operands to fp32 rounding,
// and differs from the fp32 product by about bf16's precision (so bf16 did run).
TEST(Bf16, LinearEqualsRoundedOperandsProduct) {
  struct Shape {
    int rows, in, out;
  };
  for (const Shape s : {Shape{900, 32, 32}, Shape{37, 64, 12}, Shape{101, 130, 144},
                        Shape{9, 600, 512}, Shape{3, 2, 1}, Shape{17, 2048, 40}}) {
    const auto x = random_vec(static_cast<size_t>(s.rows) * s.in, 1);
    const auto w = random_vec(static_cast<size_t>(s.out) * s.in, 2);
    const auto b = random_vec(s.out, 3);
    const auto res = random_vec(static_cast<size_t>(s.rows) * s.out, 4);
    const auto want = linear_f64(rounded(x), rounded(w), b, res, s.rows, s.in, s.out);
    const auto fp32 = linear_f64(x, w, b, res, s.rows, s.in, s.out);
    const PackedWeights pw = pack_nk(w, s.out, s.in, b);
    ASSERT_FALSE(pw.bf16.empty());
    for (const auto& [name, exec] : bf16_execs(2)) {
      std::vector<float> y(want.size(), -7.0f);
      linear(pw.view(), s.rows, x.data(), s.in, y.data(), s.out, Act::kRelu, exec, res.data(),
             s.out);
      EXPECT_LT(max_rel(y, want), 1e-5) << name << " rows " << s.rows << " in " << s.in;
      if (s.in >= 32) {
        EXPECT_GT(max_rel(y, fp32), 1e-4) << name << ": the product looks like fp32";
        EXPECT_LT(max_rel(y, fp32), 3e-2) << name;
      }
    }
  }
}

// A causal 3D conv (one segment per tap, several K blocks, time taps in separate maps) and a
// strided 2D conv, as the world model and the tokenizer run them.
TEST(Bf16, ConvsEqualRoundedOperandsProduct) {
  struct Case {
    int h, c, cout, kt, k, stride;
  };
  for (const Case cs :
       {Case{10, 32, 32, 3, 7, 1}, Case{12, 16, 40, 1, 3, 2}, Case{9, 64, 8, 2, 1, 1}}) {
    const int pad = cs.k / 2;
    const auto w =
        random_vec(static_cast<size_t>(cs.cout) * cs.c * cs.kt * cs.k * cs.k, 5, -0.2f, 0.2f);
    const auto b = random_vec(cs.cout, 6);
    std::vector<std::vector<float>> bufs;
    std::vector<FeatureMap> maps;
    for (int t = 0; t < cs.kt; ++t) {
      bufs.push_back(std::vector<float>(static_cast<size_t>(map_floats(cs.h, cs.h, pad, cs.c))));
      maps.push_back({nullptr, cs.h, cs.h, pad, cs.c, cs.c});
    }
    for (int t = 0; t < cs.kt; ++t) {
      maps[t].data = bufs[t].data();
      const auto v = random_vec(static_cast<size_t>(cs.h) * cs.h * cs.c, 10 + t);
      for (int x = 0; x < cs.h; ++x)
        for (int y = 0; y < cs.h; ++y)
          for (int ch = 0; ch < cs.c; ++ch)
            maps[t].at(x, y)[ch] = v[(static_cast<size_t>(x) * cs.h + y) * cs.c + ch];
    }
    const int oh = (cs.h + 2 * pad - cs.k) / cs.stride + 1;
    std::vector<double> want(static_cast<size_t>(oh) * oh * cs.cout);
    for (int x = 0; x < oh; ++x)
      for (int y = 0; y < oh; ++y)
        for (int o = 0; o < cs.cout; ++o) {
          double s = static_cast<double>(b[o]);
          for (int i = 0; i < cs.c; ++i)
            for (int t = 0; t < cs.kt; ++t)
              for (int dx = 0; dx < cs.k; ++dx)
                for (int dy = 0; dy < cs.k; ++dy) {
                  const int ix = x * cs.stride + dx - pad, iy = y * cs.stride + dy - pad;
                  if (ix < 0 || iy < 0 || ix >= cs.h || iy >= cs.h) continue;
                  const size_t wi =
                      ((((static_cast<size_t>(o) * cs.c + i) * cs.kt + t) * cs.k + dx) * cs.k) + dy;
                  s += static_cast<double>(round_bf16(maps[t].at(ix, iy)[i])) *
                       static_cast<double>(round_bf16(w[wi]));
                }
          want[(static_cast<size_t>(x) * oh + y) * cs.cout + o] = s;
        }
    const PackedWeights pw = pack_conv(w, b, cs.cout, cs.c, cs.kt, cs.k, cs.k);
    for (const auto& [name, exec] : bf16_execs(2)) {
      std::vector<float> out(want.size());
      const FeatureMap om{out.data(), oh, oh, 0, cs.cout, cs.cout};
      conv(pw.view(), cs.kt, cs.k, cs.k, cs.stride, pad, maps.data(), om, nullptr, Act::kNone,
           exec);
      EXPECT_LT(max_rel(out, want), 1e-5) << name << " kt " << cs.kt << " k " << cs.k;
      // With the session's scratch, the inputs are rounded once before the GEMM (a scratch too
      // small for the kt frames: rounded as read, as without one): the same bits either way.
      const long need = cs.kt * maps[0].span_floats();
      for (const long len : {need, need - 1}) {
        std::vector<std::uint16_t> scratch(static_cast<size_t>(need), 0xFFFF);
        Exec with = exec;
        with.bf16_scratch = scratch.data();
        with.bf16_scratch_len = len;
        std::vector<float> out2(want.size());
        const FeatureMap om2{out2.data(), oh, oh, 0, cs.cout, cs.cout};
        conv(pw.view(), cs.kt, cs.k, cs.k, cs.stride, pad, maps.data(), om2, nullptr, Act::kNone,
             with);
        EXPECT_EQ(out2, out) << name << " scratch " << len << " of " << need;
        const bool used = scratch.front() != 0xFFFF;
        EXPECT_EQ(used, len == need && cs.k > 1) << name;  // 1x1 convs read each value once
      }
    }
  }
}

TEST(Bf16, UpsampleConvWithAndWithoutTheRoundedInputs) {
  const int h = 7, cin = 32, cout = 16;
  const auto w = random_vec(static_cast<size_t>(cout) * cin * 9, 31, -0.2f, 0.2f);
  const auto b = random_vec(cout, 32);
  const auto packed = pack_upsample_conv(w, b, cout, cin);
  std::vector<float> ibuf(static_cast<size_t>(map_floats(h, h, 1, cin)), 0.0f);
  const FeatureMap in{ibuf.data(), h, h, 1, cin, cin};
  const auto v = random_vec(static_cast<size_t>(h) * h * cin, 33);
  for (int x = 0; x < h; ++x)
    for (int y = 0; y < h; ++y)
      for (int c = 0; c < cin; ++c) in.at(x, y)[c] = v[(static_cast<size_t>(x) * h + y) * cin + c];
  for (const auto& [name, exec] : bf16_execs(2)) {
    std::vector<float> plain(static_cast<size_t>(4) * h * h * cout), pre(plain.size());
    upsample_conv(packed, in, {plain.data(), 2 * h, 2 * h, 0, cout, cout}, Act::kNone, exec);
    std::vector<std::uint16_t> scratch(static_cast<size_t>(in.span_floats()));
    Exec with = exec;
    with.bf16_scratch = scratch.data();
    with.bf16_scratch_len = static_cast<long>(scratch.size());
    upsample_conv(packed, in, {pre.data(), 2 * h, 2 * h, 0, cout, cout}, Act::kNone, with);
    EXPECT_EQ(pre, plain) << name;
  }
}

TEST(Bf16, ThreadCountDoesNotChangeBits) {
  const int rows = 333, in = 700, out = 96;
  const auto x = random_vec(rows * in, 7);
  const auto w = random_vec(out * in, 8);
  const auto b = random_vec(out, 9);
  const PackedWeights pw = pack_nk(w, out, in, b);
  for (int t : {1, 2, 3}) {
    const auto one = bf16_execs(1), many = bf16_execs(t);
    for (size_t e = 0; e < one.size(); ++e) {
      std::vector<float> y1(rows * out), y2(rows * out);
      linear(pw.view(), rows, x.data(), in, y1.data(), out, Act::kNone, one[e].exec);
      linear(pw.view(), rows, x.data(), in, y2.data(), out, Act::kNone, many[e].exec);
      EXPECT_EQ(y1, y2) << one[e].name << " threads " << t;
    }
  }
}

// Where bf16 does not apply (no bf16 copy, odd segment length) a bf16 Exec runs the fp32 kernel
// of its ISA: bit-identical to an fp32 Exec.
TEST(Bf16, FallsBackToFp32WhereItDoesNotApply) {
  const int rows = 50, out = 20;
  for (const int in : {41, 64}) {
    const auto x = random_vec(rows * in, 11);
    const auto w = random_vec(out * in, 12);
    const PackedWeights pw = pack_nk(w, out, in, {}, in % 2 == 1);  // no copy for even in
    EXPECT_TRUE(pw.bf16.empty());
    for (Isa isa : {Isa::kPortable, Isa::kAvx2, Isa::kAvx512}) {
      if (!isa_supported(isa)) continue;
      std::vector<float> a(rows * out), c(rows * out);
      linear(pw.view(), rows, x.data(), in, a.data(), out, Act::kNone, {1, isa, false});
      linear(pw.view(), rows, x.data(), in, c.data(), out, Act::kNone, {1, isa, true});
      EXPECT_EQ(a, c) << isa_name(isa) << " in " << in;
    }
  }
}

// The AVX512_BF16 kernel and its portable twin agree closely (they may sum in another order).
TEST(Bf16, Avx512AndPortableAgree) {
  if (!(isa_supported(Isa::kAvx512) && avx512_bf16_supported()))
    GTEST_SKIP() << "no AVX512_BF16 on this CPU";
  const int rows = 211, in = 288, out = 70;
  const auto x = random_vec(rows * in, 13);
  const auto w = random_vec(out * in, 14);
  const auto b = random_vec(out, 15);
  const PackedWeights pw = pack_nk(w, out, in, b);
  std::vector<float> p(rows * out), a(rows * out);
  linear(pw.view(), rows, x.data(), in, p.data(), out, Act::kNone, {1, Isa::kPortable, true});
  linear(pw.view(), rows, x.data(), in, a.data(), out, Act::kNone, {1, Isa::kAvx512, true});
  std::vector<double> pd(p.begin(), p.end());
  EXPECT_LT(max_rel(a, pd), 1e-5);
}

}  // namespace
}  // namespace occwm::kernels
