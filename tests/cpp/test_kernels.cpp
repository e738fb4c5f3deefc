// Optimised kernels (every ISA this CPU has) against the plain reference kernels.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <type_traits>
#include <vector>

#include "kernels/activation.h"
#include "kernels/conv.h"
#include "kernels/fast_math.h"
#include "kernels/isa.h"
#include "kernels/ops.h"
#include "kernels/reference.h"
#include "occwm/session.h"
#include "test_random.h"

namespace occwm::kernels {
namespace {

using occwm::testing::random_vec;

ref::Image random_image(int h, int w, int c, unsigned seed) {
  ref::Image im(h, w, c);
  im.v = random_vec(im.v.size(), seed);
  return im;
}

// A padded map holding a copy of `im` (owning storage).
struct OwnedMap {
  std::vector<float> buf;
  FeatureMap map;
  OwnedMap(int h, int w, int c, int pad, int stride = 0) {
    map = {nullptr, h, w, pad, stride ? stride : c, c};
    buf.assign(static_cast<size_t>(map.span_floats()), 0.0f);
    map.data = buf.data();
  }
  explicit OwnedMap(const ref::Image& im, int pad) : OwnedMap(im.h, im.w, im.c, pad) {
    for (int x = 0; x < im.h; ++x)
      for (int y = 0; y < im.w; ++y)
        for (int c = 0; c < im.c; ++c) map.at(x, y)[c] = im.at(x, y, c);
  }
  ref::Image image() const {
    ref::Image im(map.h, map.w, map.channels);
    for (int x = 0; x < map.h; ++x)
      for (int y = 0; y < map.w; ++y)
        for (int c = 0; c < map.channels; ++c) im.at(x, y, c) = map.at(x, y)[c];
    return im;
  }
};

double max_rel(const std::vector<float>& a, const std::vector<float>& b) {
  double err = 0.0, scale = 1e-30;
  for (size_t i = 0; i < a.size(); ++i) {
    err = std::max(err, std::abs(static_cast<double>(a[i]) - static_cast<double>(b[i])));
    scale = std::max(scale, std::abs(static_cast<double>(b[i])));
  }
  return err / scale;
}

std::vector<Isa> isas() {
  std::vector<Isa> v;
  for (Isa i : {Isa::kPortable, Isa::kAvx2, Isa::kAvx512})
    if (isa_supported(i)) v.push_back(i);
  return v;
}

TEST(Isa, NamesRoundTripAndPortableAlwaysSupported) {
  EXPECT_TRUE(isa_supported(Isa::kPortable));
  for (Isa i : {Isa::kPortable, Isa::kAvx2, Isa::kAvx512}) {
    Isa back = Isa::kPortable;
    ASSERT_TRUE(parse_isa(isa_name(i), &back));
    EXPECT_EQ(back, i);
  }
  Isa dummy;
  EXPECT_FALSE(parse_isa("sse9", &dummy));
  EXPECT_TRUE(isa_supported(best_supported_isa()));
}

// One enum: the session's request (KernelIsa) is the kernels' Isa; "auto" is a request only,
// never parsed as a kernel choice, and a kernel handed it runs the portable loop.
TEST(Isa, TheSessionEnumIsTheKernelEnum) {
  static_assert(std::is_same_v<Isa, occwm::KernelIsa>);
  EXPECT_EQ(isa_name(Isa::kAuto), "auto");
  EXPECT_STREQ(occwm::kernel_isa_name(occwm::KernelIsa::kAvx512), "avx512");
  Isa parsed = Isa::kPortable;
  EXPECT_FALSE(parse_isa("auto", &parsed));
  EXPECT_NE(best_supported_isa(), Isa::kAuto);
  std::vector<float> a = {-2.f, -0.5f, 0.f, 1.f, 3.f};
  std::vector<float> b = a;
  silu_row(a.data(), static_cast<long>(a.size()), Isa::kAuto);
  silu_row(b.data(), static_cast<long>(b.size()), Isa::kPortable);
  EXPECT_EQ(a, b);
}

// Linear layers of several shapes (partial panels, partial row tiles), residual, ReLU.
TEST(Gemm, LinearMatchesReferenceOnEveryIsa) {
  struct Shape {
    int rows, in, out;
  };
  for (const Shape s : {Shape{900, 32, 32}, Shape{37, 64, 12}, Shape{101, 130, 144},
                        Shape{9, 600, 512}, Shape{1, 5, 1}}) {
    const auto x = random_vec(static_cast<size_t>(s.rows) * s.in, 1);
    const auto w = random_vec(static_cast<size_t>(s.out) * s.in, 2);
    const auto b = random_vec(s.out, 3);
    const auto res = random_vec(static_cast<size_t>(s.rows) * s.out, 4);
    auto want = ref::linear(x, s.in, w.data(), b.data(), s.out);
    for (size_t i = 0; i < want.size(); ++i) want[i] = std::max(want[i] + res[i], 0.0f);
    const PackedWeights pw = pack_nk(w, s.out, s.in, b);
    for (Isa isa : isas()) {
      for (int threads : {1, 2}) {
        std::vector<float> y(want.size(), -7.0f);
        linear(pw.view(), s.rows, x.data(), s.in, y.data(), s.out, Act::kRelu, {threads, isa},
               res.data(), s.out);
        EXPECT_LT(max_rel(y, want), 1e-5)
            << isa_name(isa) << " rows " << s.rows << " in " << s.in << " out " << s.out;
      }
    }
  }
}

// Act::kSilu applies silu_row to each finished tile: bit for bit the unactivated product
// followed by silu_row of the kernel's ISA over the same column runs (32 columns on AVX-512,
// halves of 16 elsewhere: silu_row's vector body and scalar tail may differ by an ulp, so the
// runs matter), for fp32 and bf16 operands, partial panels, 1-2 threads.
TEST(Gemm, SiluEpilogueEqualsSiluAfterTheProduct) {
  struct Shape {
    int rows, in, out;
  };
  for (const Shape s : {Shape{900, 32, 64}, Shape{37, 1100, 12}, Shape{5, 64, 40}}) {
    const auto x = random_vec(static_cast<size_t>(s.rows) * s.in, 5, -3.0f, 3.0f);
    const auto w = random_vec(static_cast<size_t>(s.out) * s.in, 6);
    const auto b = random_vec(s.out, 7);
    const PackedWeights pw = pack_nk(w, s.out, s.in, b);
    for (Isa isa : isas()) {
      for (bool bf16 : {false, true}) {
        // The bf16 portable kernel runs off AVX512_BF16; its SiLU is the portable one.
        const bool avx512 = isa == Isa::kAvx512 && (!bf16 || avx512_bf16_supported());
        const Isa silu_isa = bf16 && !avx512 ? Isa::kPortable : isa;
        const int run = avx512 ? 32 : 16;
        for (int threads : {1, 2}) {
          const Exec e{threads, isa, bf16};
          std::vector<float> want(static_cast<size_t>(s.rows) * s.out), got(want.size());
          linear(pw.view(), s.rows, x.data(), s.in, want.data(), s.out, Act::kNone, e);
          for (int r = 0; r < s.rows; ++r)
            for (int c0 = 0; c0 < s.out; c0 += run)
              silu_row(want.data() + static_cast<long>(r) * s.out + c0, std::min(run, s.out - c0),
                       silu_isa);
          linear(pw.view(), s.rows, x.data(), s.in, got.data(), s.out, Act::kSilu, e);
          EXPECT_EQ(got, want) << isa_name(isa) << (bf16 ? " bf16 " : " fp32 ") << threads
                               << " threads, in " << s.in;
        }
      }
    }
  }
}

TEST(Gemm, StridedOutputLeavesOtherColumnsAndResidualMayAliasOutput) {
  const int rows = 50, in = 40, out = 20, ldo = 48;
  const auto x = random_vec(rows * in, 5);
  const auto w = random_vec(out * in, 6);
  const PackedWeights pw = pack_nk(w, out, in, {});
  const auto want = ref::linear(x, in, w.data(), nullptr, out);
  for (Isa isa : isas()) {
    std::vector<float> y(rows * ldo, 0.5f);
    // y[:, 4:24] = x W^T + y[:, 4:24]  (in place)
    linear(pw.view(), rows, x.data(), in, y.data() + 4, ldo, Act::kNone, {1, isa}, y.data() + 4,
           ldo);
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < ldo; ++c) {
        const float v = y[r * ldo + c];
        if (c < 4 || c >= 24)
          EXPECT_EQ(v, 0.5f);
        else
          EXPECT_NEAR(v, want[r * out + c - 4] + 0.5f, 1e-4) << isa_name(isa);
      }
  }
}

TEST(Gemm, ThreadCountDoesNotChangeBits) {
  const int rows = 333, in = 700, out = 96;
  const auto x = random_vec(rows * in, 7);
  const auto w = random_vec(out * in, 8);
  const auto b = random_vec(out, 9);
  const PackedWeights pw = pack_nk(w, out, in, b);
  for (Isa isa : isas()) {
    std::vector<float> y1(rows * out), y2(rows * out), y3(rows * out);
    linear(pw.view(), rows, x.data(), in, y1.data(), out, Act::kNone, {1, isa});
    linear(pw.view(), rows, x.data(), in, y2.data(), out, Act::kNone, {2, isa});
    linear(pw.view(), rows, x.data(), in, y3.data(), out, Act::kNone, {3, isa});
    EXPECT_EQ(y1, y2) << isa_name(isa);
    EXPECT_EQ(y1, y3) << isa_name(isa);
  }
}

TEST(Conv, Conv2dMatchesReference) {
  struct Case {
    int h, cin, cout, k, stride, pad, map_pad;
  };
  for (const Case cs :
       {Case{12, 8, 16, 3, 1, 1, 1}, Case{12, 8, 16, 3, 2, 1, 1}, Case{10, 5, 40, 7, 1, 3, 3},
        Case{9, 16, 8, 1, 1, 0, 1}, Case{11, 4, 33, 3, 1, 1, 3}}) {
    const ref::Image in = random_image(cs.h, cs.h, cs.cin, 11);
    const auto w = random_vec(static_cast<size_t>(cs.cout) * cs.cin * cs.k * cs.k, 12, -0.3f, 0.3f);
    const auto b = random_vec(cs.cout, 13);
    const ref::Image want = ref::conv2d(in, w.data(), b.data(), cs.cout, cs.k, cs.stride, cs.pad);
    const PackedWeights pw = pack_conv(w, b, cs.cout, cs.cin, 1, cs.k, cs.k);
    const OwnedMap src(in, cs.map_pad);
    for (Isa isa : isas()) {
      OwnedMap dst(want.h, want.w, cs.cout, 2);
      conv(pw.view(), 1, cs.k, cs.k, cs.stride, cs.pad, &src.map, dst.map, nullptr, Act::kNone,
           {2, isa});
      EXPECT_LT(max_rel(dst.image().v, want.v), 1e-5) << isa_name(isa) << " k " << cs.k;
      // the border of the destination stays zero
      EXPECT_EQ(dst.buf.front(), 0.0f);
      EXPECT_EQ(dst.buf.back(), 0.0f);
    }
  }
}

TEST(Conv, UpsampleConvEqualsTheConvOfTheUpsampledMap) {
  for (const auto& [h, w, cin, cout] :
       {std::array{6, 5, 8, 16}, std::array{7, 7, 16, 33}, std::array{3, 4, 64, 32}}) {
    const ref::Image in = random_image(h, w, cin, 21);
    const auto wt = random_vec(static_cast<size_t>(cout) * cin * 9, 22, -0.3f, 0.3f);
    const auto b = random_vec(cout, 23);
    const ref::Image want = ref::conv2d(ref::upsample2x(in), wt.data(), b.data(), cout, 3, 1, 1);
    const auto packed = pack_upsample_conv(wt, b, cout, cin);
    const OwnedMap src(in, 1);
    for (Isa isa : isas()) {
      for (int threads : {1, 2}) {
        OwnedMap dst(2 * h, 2 * w, cout, 1);
        upsample_conv(packed, src.map, dst.map, Act::kNone, {threads, isa});
        EXPECT_LT(max_rel(dst.image().v, want.v), 1e-5) << isa_name(isa) << " cout " << cout;
        EXPECT_EQ(dst.buf.front(), 0.0f);  // the border stays zero
        EXPECT_EQ(dst.buf.back(), 0.0f);
      }
    }
  }
  EXPECT_THROW(pack_upsample_conv(std::vector<float>(10), std::vector<float>(2), 2, 1),
               std::invalid_argument);
}

TEST(Conv, CausalConv3dAsTapStackMatchesReference) {
  const int h = 10, c = 8, cout = 16;
  for (const auto& [kt, k] : {std::pair{3, 7}, std::pair{3, 3}, std::pair{7, 1}}) {
    std::vector<ref::Image> frames;
    for (int t = 0; t < kt; ++t) frames.push_back(random_image(h, h, c, 20 + t));
    const auto w = random_vec(static_cast<size_t>(cout) * c * kt * k * k, 30, -0.2f, 0.2f);
    const auto b = random_vec(cout, 31);
    const ref::Image res = random_image(h, h, cout, 32);
    ref::Image want = ref::causal_conv3d(frames, w.data(), b.data(), cout, kt, k, k);
    for (size_t i = 0; i < want.v.size(); ++i) want.v[i] = std::max(want.v[i] + res.v[i], 0.0f);
    const PackedWeights pw = pack_conv(w, b, cout, c, kt, k, k);
    std::vector<OwnedMap> maps;
    for (const auto& f : frames) maps.emplace_back(f, k / 2);
    std::vector<FeatureMap> fm;
    for (const auto& m : maps) fm.push_back(m.map);
    const OwnedMap r(res, 0);
    for (Isa isa : isas()) {
      OwnedMap dst(h, h, cout, 0);
      conv(pw.view(), kt, k, k, 1, k / 2, fm.data(), dst.map, &r.map, Act::kRelu, {2, isa});
      EXPECT_LT(max_rel(dst.image().v, want.v), 1e-5) << isa_name(isa) << " kt " << kt;
    }
  }
}

TEST(Ops, GroupNormSiluMatchesReference) {
  const ref::Image in = random_image(13, 13, 24, 40);
  const auto g = random_vec(24, 41, 0.5f, 1.5f);
  const auto b = random_vec(24, 42);
  ref::Image want = ref::group_norm(in, 4, 1e-6f, g.data(), b.data());
  ref::silu(want.v);
  const OwnedMap src(in, 0);
  std::vector<double> partial(2 * 13 * 4);
  for (int threads : {1, 2}) {
    OwnedMap dst(13, 13, 24, 1);
    group_norm(src.map, 4, 1e-6f, g.data(), b.data(), true, dst.map, partial.data(),
               {threads, Isa::kPortable});
    EXPECT_LT(max_rel(dst.image().v, want.v), 2e-6);
  }
}

TEST(Ops, ResidualLayerNormModulateMatchesReference) {
  const int rows = 77, c = 64;
  const auto x = random_vec(rows * c, 50);
  const auto res = random_vec(rows * c, 51);
  const auto alpha = random_vec(c, 52);
  const auto mul = random_vec(c, 53);
  const auto add = random_vec(c, 54);
  const auto want =
      ref::residual_layer_norm(x, c, alpha.data(), res.data(), 1e-6f, mul.data(), add.data());
  std::vector<float> out(rows * c);
  residual_layer_norm(rows, c, x.data(), alpha.data(), res.data(), 1e-6f, mul.data(), add.data(),
                      out.data(), {2, Isa::kPortable});
  EXPECT_LT(max_rel(out, want), 2e-6);
  const auto want2 = ref::residual_layer_norm(x, c, nullptr, nullptr, 1e-5f, mul.data(), nullptr);
  residual_layer_norm(rows, c, x.data(), nullptr, nullptr, 1e-5f, mul.data(), nullptr, out.data(),
                      {1, Isa::kPortable});
  EXPECT_LT(max_rel(out, want2), 2e-6);
}

TEST(Ops, CellAttentionMatchesReference) {
  const float slopes[4] = {0.25f, 0.0625f, 0.015625f, 0.00390625f};
  // head_dim 16 and 32 take the AVX-512 kernel, 8 its fallback to the portable loop.
  for (const auto& [heads, hd] : {std::pair{4, 16}, std::pair{2, 32}, std::pair{3, 8}})
    for (Isa isa : isas())
      for (int n : {1, 5, 16, 40}) {
        const int cells = 50, dim = heads * hd;
        const auto q = random_vec(cells * dim, 60);
        std::vector<std::vector<float>> k, v;
        std::vector<const float*> kp, vp;
        for (int j = 0; j < n; ++j) {
          k.push_back(random_vec(cells * dim, 61 + j));
          v.push_back(random_vec(cells * dim, 100 + j));
        }
        for (int j = 0; j < n; ++j) {
          kp.push_back(k[j].data());
          vp.push_back(v[j].data());
        }
        const auto want = ref::attention(q, k, v, cells, heads, hd, slopes);
        std::vector<float> out(cells * dim);
        cell_attention(cells, heads, hd, q.data(), kp.data(), vp.data(), n, slopes, out.data(),
                       {2, isa});
        EXPECT_LT(max_rel(out, want), 2e-6) << isa_name(isa) << " n " << n << " head_dim " << hd;
      }
}

TEST(Ops, EmbeddingArgmaxSoftmax) {
  const int rows = 30, dim = 6;
  const auto table = random_vec(512 * dim, 70);
  std::vector<std::int32_t> tok(rows * rows);
  for (size_t i = 0; i < tok.size(); ++i) tok[i] = static_cast<std::int32_t>((i * 37) % 512);
  OwnedMap m(rows, rows, dim, 1);
  embed_tokens(tok.data(), table.data(), m.map, {2, Isa::kPortable});
  EXPECT_EQ(m.image().v, ref::embedding(tok, table.data(), dim));

  auto scores = random_vec(40 * 17, 72);
  scores[3 * 17 + 5] = scores[3 * 17 + 9] = 5.0f;  // a tie: lowest index wins
  std::vector<std::int32_t> am(40);
  argmax_rows(40, 17, scores.data(), am.data(), {2, Isa::kPortable});
  EXPECT_EQ(am, ref::argmax_rows(scores, 17));
  EXPECT_EQ(am[3], 5);
  std::vector<float> sm(scores.size());
  softmax_rows(40, 17, scores.data(), sm.data(), {2, Isa::kPortable});
  EXPECT_LT(max_rel(sm, ref::softmax_rows(scores, 17)), 1e-6);
}

// argmax / argmin on every ISA equal the portable scan: ties inside a lane and across lanes
// (lowest index wins), -0 against +0, rows holding NaN (AVX-512 leaves them to the scan), widths
// the vector kernel takes (16, 512) and one it does not (17).
TEST(Ops, ArgmaxArgminRowsOnEveryIsa) {
  for (int n : {16, 17, 512}) {
    const int rows = 37;
    auto s = random_vec(static_cast<size_t>(rows) * n, 73);
    auto row = [&](int r) { return s.data() + static_cast<long>(r) * n; };
    row(1)[n - 1] = row(1)[2] = 7.0f;       // tie, far apart (across lanes for n >= 16)
    row(2)[n - 1] = row(2)[n - 2] = -7.0f;  // tie of the minimum, neighbours
    row(3)[0] = 9.0f;                       // the first element wins
    for (int j = 0; j < n; ++j) row(4)[j] = 0.0f;
    row(4)[n / 2] = -0.0f;          // all equal: index 0
    row(5)[n / 3] = std::nanf("");  // NaN inside a row
    row(6)[0] = std::nanf("");      // NaN first
    for (bool max : {true, false}) {
      std::vector<std::int32_t> want(rows);
      if (max) {
        argmax_rows(rows, n, s.data(), want.data(), {1, Isa::kPortable});
        EXPECT_EQ(want, ref::argmax_rows(s, n));
        EXPECT_EQ(want[1], 2);
        EXPECT_EQ(want[3], 0);
      } else {
        argmin_rows(rows, n, s.data(), want.data(), {1, Isa::kPortable});
        EXPECT_EQ(want[2], n - 2);
      }
      EXPECT_EQ(want[4], 0);
      for (Isa isa : isas()) {
        for (int threads : {1, 2}) {
          std::vector<std::int32_t> got(rows, -2);
          if (max) {
            argmax_rows(rows, n, s.data(), got.data(), {threads, isa});
          } else {
            argmin_rows(rows, n, s.data(), got.data(), {threads, isa});
          }
          EXPECT_EQ(got, want) << isa_name(isa) << (max ? " argmax" : " argmin") << " n " << n;
        }
      }
    }
  }
}

TEST(Ops, NearestCodeViaGemmMatchesDirectDistances) {
  const int n = 200, dim = 64, codes = 512;
  const auto z = random_vec(n * dim, 80);
  const auto cb = random_vec(codes * dim, 81);
  // scores = |e|^2 - 2 z.e: B = -2 e^T, bias = |e|^2
  std::vector<float> neg2(cb.size()), norms(codes);
  for (size_t i = 0; i < cb.size(); ++i) neg2[i] = -2.0f * cb[i];
  for (int k = 0; k < codes; ++k) {
    double s = 0.0;
    for (int d = 0; d < dim; ++d) s += static_cast<double>(cb[k * dim + d] * cb[k * dim + d]);
    norms[k] = static_cast<float>(s);
  }
  const PackedWeights pw = pack_nk(neg2, codes, dim, norms);
  const auto want = ref::nearest_code(z, dim, cb.data(), codes);
  for (Isa isa : isas()) {
    std::vector<float> scores(n * codes);
    linear(pw.view(), n, z.data(), dim, scores.data(), codes, Act::kNone, {2, isa});
    std::vector<std::int32_t> got(n);
    argmin_rows(n, codes, scores.data(), got.data(), {2, isa});
    EXPECT_EQ(got, want) << isa_name(isa);
  }
}

TEST(Ops, ClassifyVoxelsArgmaxAndProbabilities) {
  const int cells = 20, depth = 36, dim = 8, classes = 12;
  const auto f = random_vec(cells * depth * dim, 90);
  const auto w = random_vec(classes * dim, 91);
  const auto b = random_vec(classes, 92);
  std::vector<std::uint8_t> labels(cells * depth);
  std::vector<float> probs(cells * depth * classes), logits(probs.size());
  classify_voxels(cells, depth, dim, classes, f.data(), depth * dim, w.data(), b.data(),
                  labels.data(), probs.data(), logits.data(), {2, Isa::kPortable});
  const auto want_logits = ref::linear(f, dim, w.data(), b.data(), classes);
  EXPECT_LT(max_rel(logits, want_logits), 1e-6);
  const auto want_labels = ref::argmax_rows(want_logits, classes);
  for (size_t i = 0; i < labels.size(); ++i) EXPECT_EQ(labels[i], want_labels[i]);
  EXPECT_LT(max_rel(probs, ref::softmax_rows(want_logits, classes)), 1e-6);
}

// The labels-only path (what a forecast asks for): AVX-512 puts 16 voxels in the lanes and must
// give the portable kernel's labels; voxel counts that leave a partial block, dims 1-8, 12 and 13
// classes, 1-3 threads.
TEST(Ops, ClassifyVoxelsLabelsOnEveryIsa) {
  for (const auto& [cells, depth, dim, classes] :
       {std::array{7, 36, 4, 12}, std::array{5, 13, 1, 13}, std::array{9, 20, 8, 12},
        std::array{1, 3, 5, 2}}) {
    const auto f = random_vec(static_cast<size_t>(cells) * depth * dim, 93);
    const auto w = random_vec(static_cast<size_t>(classes) * dim, 94);
    const auto b = random_vec(classes, 95);
    const auto want_logits = ref::linear(f, dim, w.data(), b.data(), classes);
    const auto want = ref::argmax_rows(want_logits, classes);
    std::vector<std::uint8_t> portable(static_cast<size_t>(cells) * depth);
    classify_voxels(cells, depth, dim, classes, f.data(), depth * dim, w.data(), b.data(),
                    portable.data(), nullptr, nullptr, {1, Isa::kPortable});
    for (size_t i = 0; i < portable.size(); ++i) ASSERT_EQ(portable[i], want[i]) << i;
    for (Isa isa : isas()) {
      for (int threads : {1, 3}) {
        // 0xEE marks the byte past the last voxel: the masked tail must not write it.
        std::vector<std::uint8_t> got(portable.size() + 1, 0xEE);
        classify_voxels(cells, depth, dim, classes, f.data(), depth * dim, w.data(), b.data(),
                        got.data(), nullptr, nullptr, {threads, isa});
        EXPECT_EQ(got.back(), 0xEE) << isa_name(isa);
        got.pop_back();
        EXPECT_EQ(got, portable) << isa_name(isa) << " " << threads << " threads, dim " << dim;
      }
    }
  }
}

TEST(Ops, FastExpAndSiluRowOnEveryIsa) {
  double worst = 0.0;
  for (float v = -87.0f; v < 88.3f; v += 0.0137f) {
    const double want = std::exp(static_cast<double>(v));
    worst = std::max(worst, std::abs(static_cast<double>(exp_fast(v)) - want) / want);
  }
  EXPECT_LT(worst, 3e-7);
  EXPECT_GT(exp_fast(1000.0f), 1e38f);  // saturates, never inf
  EXPECT_EQ(exp_fast(-1000.0f) > 0.0f, true);
  // NaN is clamped too (its conversion to the exponent's int would be undefined: fuzz_session
  // found it under UBSan), and SiLU still propagates it.
  const float nan = std::numeric_limits<float>::quiet_NaN();
  EXPECT_TRUE(std::isfinite(exp_fast(nan)));
  EXPECT_TRUE(std::isnan(silu_fast(nan)));
  auto x = random_vec(1001, 107, -30.0f, 30.0f);
  x[3] = -200.0f;
  x[4] = 200.0f;
  auto want = x;
  ref::silu(want);
  for (Isa isa : isas()) {
    auto y = x;
    silu_row(y.data(), static_cast<long>(y.size()), isa);
    EXPECT_LT(max_rel(y, want), 1e-6) << isa_name(isa);
    EXPECT_EQ(y[4], 200.0f);
  }
}

TEST(Ops, SiluChannelAffineLinearVector) {
  auto x = random_vec(10000, 100, -20.0f, 20.0f);
  auto want = x;
  ref::silu(want);
  silu_inplace(x.data(), static_cast<long>(x.size()), {2, Isa::kPortable});
  EXPECT_LT(max_rel(x, want), 1e-6);

  const ref::Image in = random_image(6, 6, 5, 101);
  const auto sc = random_vec(5, 102), sh = random_vec(5, 103);
  OwnedMap out(6, 6, 5, 3);
  channel_affine(in.v.data(), 5, sc.data(), sh.data(), out.map, {2, Isa::kPortable});
  const ref::Image got = out.image();
  for (size_t i = 0; i < in.v.size(); ++i)
    EXPECT_FLOAT_EQ(got.v[i], in.v[i] * sc[i % 5] + sh[i % 5]);

  const auto w = random_vec(7 * 18, 104), b = random_vec(7, 105), v = random_vec(18, 106);
  std::vector<float> y(7);
  linear_vector(w.data(), b.data(), 7, 18, v.data(), y.data());
  EXPECT_LT(max_rel(y, ref::linear(v, 18, w.data(), b.data(), 7)), 1e-6);
}

}  // namespace
}  // namespace occwm::kernels
