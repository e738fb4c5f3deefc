// The int8 GEMM (kernels/gemm_int8.h): every entry of its dispatch table equal bit for bit to
// the portable loop (bias, residual aliasing the output, ReLU, several segments, conv-style row
// offsets, odd row and column counts, 1 and 2 threads); exact on operands the quantisation
// represents; close to the fp32 GEMM on random ones; the activation quantiser's AVX-512 bytes
// equal the portable ones, NaN and infinities included.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "kernels/dispatch.h"
#include "kernels/gemm.h"
#include "kernels/gemm_int8.h"
#include "kernels/isa.h"
#include "kernels/reference.h"
#include "test_random.h"

namespace occwm::kernels {
namespace {

using occwm::testing::random_vec;

struct Case {
  int m, n, nseg, seg_len;
  bool bias, res;
  Act act;
};

std::vector<std::uint8_t> random_u8(std::size_t n, unsigned seed) {
  std::vector<std::uint8_t> v(n);
  std::uint32_t h = seed * 2654435761u + 1u;
  for (auto& x : v) {
    h ^= h << 13;
    h ^= h >> 17;
    h ^= h << 5;
    x = static_cast<std::uint8_t>(h >> 24);
  }
  return v;
}

// out = the GEMM of a case, from `fn` (an entry of the table).
std::vector<float> run(const Case& k, GemmInt8Fn* fn, int threads, Isa isa) {
  const int K = k.nseg * k.seg_len;
  const auto w = random_vec(static_cast<std::size_t>(k.n) * K, 11);
  const auto bias = k.bias ? random_vec(static_cast<std::size_t>(k.n), 12) : std::vector<float>{};
  const PackedInt8 b = pack_int8_nk(w, k.n, K, bias);
  // Segment s of row m at seg[s] + m * stride: a row stride wider than the segment, so that
  // the segments interleave as a conv's taps do.
  const long stride = k.seg_len + 8;
  const auto a = random_u8(static_cast<std::size_t>(k.m + k.nseg) * stride, 13);
  std::vector<const std::uint8_t*> seg;
  for (int s = 0; s < k.nseg; ++s) seg.push_back(a.data() + s * stride);
  std::vector<float> out = random_vec(static_cast<std::size_t>(k.m) * k.n, 14);
  Int8GemmCall c;
  c.m = k.m;
  c.seg = seg.data();
  c.nseg = k.nseg;
  c.seg_len = k.seg_len;
  c.a = Rows::dense(stride);
  c.b = &b;
  c.a_scale = 0.0123f;
  c.a_zero = 37;
  c.out = out.data();
  c.o = Rows::dense(k.n);
  c.res = k.res ? out.data() : nullptr;  // aliasing the output, as the engine's residuals do
  c.r = Rows::dense(k.n);
  c.act = k.act;
  Exec e;
  e.threads = threads;
  e.isa = isa;
  EXPECT_TRUE(int8_applies(c));
  EXPECT_TRUE(fn(c, e));
  return out;
}

// One segment of K per dense row, the output dense.
Int8GemmCall dense_call(int m, int n, int K, const std::uint8_t* const* seg, const PackedInt8& b,
                        float sa, int za, float* out) {
  Int8GemmCall c;
  c.m = m;
  c.seg = seg;
  c.nseg = 1;
  c.seg_len = K;
  c.a = Rows::dense(K);
  c.b = &b;
  c.a_scale = sa;
  c.a_zero = za;
  c.out = out;
  c.o = Rows::dense(n);
  return c;
}

const Case kCases[] = {
    {37, 45, 3, 32, true, true, Act::kRelu},    {8, 32, 1, 4, false, false, Act::kNone},
    {900, 32, 49, 32, true, false, Act::kNone}, {29, 70, 2, 540, true, true, Act::kNone},
    {1, 1, 1, 8, true, false, Act::kRelu},
};

TEST(GemmInt8, EveryEntryEqualsThePortableLoop) {
  const auto table = gemm_int8_table();
  ASSERT_FALSE(table.empty());
  EXPECT_EQ(table.back().isa, Isa::kPortable);
  EXPECT_STREQ(table.back().name, "int8_portable");
  int tested = 0;
  for (const auto& entry : table) {
    if (!isa_supported(entry.isa)) continue;
    ++tested;
    for (const Case& k : kCases)
      for (int threads : {1, 2}) {
        const auto want = run(k, table.back().fn, 1, Isa::kPortable);
        const auto got = run(k, entry.fn, threads, entry.isa);
        EXPECT_TRUE(got == want) << entry.name << " m=" << k.m << " n=" << k.n
                                 << " K=" << k.nseg * k.seg_len << " threads=" << threads;
      }
  }
  EXPECT_GE(tested, 1);
  if (isa_supported(Isa::kAvx512) && !avx512_vnni_supported())
    GTEST_LOG_(INFO) << "no AVX512_VNNI: the avx512 entry ran the portable loop";
}

// Weights that are multiples of their row's scale and activations on the quantisation grid:
// the int8 GEMM is the reference product (ref::linear, double sums) up to fp32 rounding.
TEST(GemmInt8, RepresentedOperandsGiveTheFp32Product) {
  const int m = 24, n = 40, K = 64;
  std::vector<float> w(static_cast<std::size_t>(n) * K), x(static_cast<std::size_t>(m) * K);
  // Row j: integers of -127..127 times 1/64, its first 127 (so the row's scale is 1/64).
  for (int j = 0; j < n; ++j)
    for (int kk = 0; kk < K; ++kk)
      w[static_cast<std::size_t>(j) * K + kk] =
          static_cast<float>(kk == 0 ? 127 : (kk * 7 + j * 3) % 255 - 127) / 64.0f;
  const float sa = 0.25f;
  const int za = 100;
  std::vector<std::uint8_t> q(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) {
    q[i] = static_cast<std::uint8_t>((i * 37) % 256);
    x[i] = sa * static_cast<float>(q[i] - za);
  }
  const PackedInt8 b = pack_int8_nk(w, n, K, {});
  const std::uint8_t* seg = q.data();
  std::vector<float> got(static_cast<std::size_t>(m) * n);
  gemm_int8(dense_call(m, n, K, &seg, b, sa, za, got.data()), Exec{});
  const std::vector<float> want = ref::linear(x, K, w.data(), nullptr, n);
  for (std::size_t i = 0; i < got.size(); ++i)
    EXPECT_NEAR(got[i], want[i], 1e-5f * (1.0f + std::fabs(want[i]))) << i;
}

// Random operands: per-column int8 weights and uint8 activations quantised from fp32 land within
// a few quantisation steps of the fp32 GEMM.
TEST(GemmInt8, CloseToTheFp32Gemm) {
  const int m = 64, n = 48, K = 288;
  const auto w = random_vec(static_cast<std::size_t>(n) * K, 21);
  const auto x = random_vec(static_cast<std::size_t>(m) * K, 22, 0.0f, 3.0f);
  const float sa = 3.0f / 255.0f;
  std::vector<std::uint8_t> q(x.size());
  quantize_u8(x.data(), static_cast<long>(x.size()), 1.0f / sa, 0, q.data(), Exec{});
  const PackedInt8 b = pack_int8_nk(w, n, K, {});
  const std::uint8_t* seg = q.data();
  std::vector<float> got(static_cast<std::size_t>(m) * n);
  gemm_int8(dense_call(m, n, K, &seg, b, sa, 0, got.data()), Exec{});
  const std::vector<float> want = ref::linear(x, K, w.data(), nullptr, n);
  float err = 0.0f, scale = 0.0f;
  for (std::size_t i = 0; i < got.size(); ++i) {
    err = std::max(err, std::fabs(got[i] - want[i]));
    scale = std::max(scale, std::fabs(want[i]));
  }
  EXPECT_LT(err / scale, 0.02f);
}

TEST(GemmInt8, QuantiserIsTheSameOnEveryIsaAndSaturates) {
  std::vector<float> x = random_vec(1000, 31, -400.0f, 400.0f);
  const float special[] = {std::numeric_limits<float>::quiet_NaN(),
                           std::numeric_limits<float>::infinity(),
                           -std::numeric_limits<float>::infinity(),
                           1e30f,
                           -1e30f,
                           0.0f,
                           -0.0f,
                           2.5f,
                           3.5f,
                           -2.5f};
  for (float s : special) x.push_back(s);
  std::vector<std::uint8_t> p(x.size()), v(x.size());
  Exec portable;
  portable.isa = Isa::kPortable;
  quantize_u8(x.data(), static_cast<long>(x.size()), 0.5f, 128, p.data(), portable);
  if (isa_supported(Isa::kAvx512)) {
    Exec avx;
    avx.isa = Isa::kAvx512;
    quantize_u8(x.data(), static_cast<long>(x.size()), 0.5f, 128, v.data(), avx);
    EXPECT_TRUE(v == p);
  }
  const std::size_t s0 = x.size() - 10;
  EXPECT_EQ(p[s0 + 0], 0);    // NaN -> the lowest code
  EXPECT_EQ(p[s0 + 1], 255);  // +inf saturates
  EXPECT_EQ(p[s0 + 2], 0);
  EXPECT_EQ(p[s0 + 5], 128);  // zero is the zero point
  EXPECT_EQ(p[s0 + 7], 129);  // 1.25 -> 1
  EXPECT_EQ(p[s0 + 8], 130);  // 1.75 -> 2
}

TEST(GemmInt8, RefusesWhatItDoesNotTake) {
  EXPECT_THROW(pack_int8_nk(std::vector<float>(6, 1.0f), 2, 3, {}), std::invalid_argument);
  const PackedInt8 b = pack_int8_nk(std::vector<float>(8, 1.0f), 2, 4, {});
  std::vector<std::uint8_t> a(16, 1);
  const std::uint8_t* seg = a.data();
  std::vector<float> out(4, -7.0f);
  Int8GemmCall c = dense_call(2, 2, 4, &seg, b, 1.0f, 0, out.data());
  c.seg_len = 6;  // not a multiple of 4, and K != b.k
  EXPECT_FALSE(int8_applies(c));
  gemm_int8(c, Exec{});
  EXPECT_EQ(out, std::vector<float>(4, -7.0f));
}

}  // namespace
}  // namespace occwm::kernels
