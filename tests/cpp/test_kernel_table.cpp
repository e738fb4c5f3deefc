// The op-by-op test: every entry of the kernels' dispatch tables (kernels/dispatch.h) that this
// CPU can run, called on its own, against the reference twin of its op (kernels/reference.h,
// geo_reference.h), with the tolerance of the entry's precision:
//   fp32: max |got - want| <= 1e-5 x max |want| (the kernels sum in their own order, FMA or not);
//   bf16: 2e-2 x max |want| (both operands rounded to 8 significant bits, fp32 sums);
//   labels and indices: equal, except a label whose two best reference logits are within 1e-4.
// Every entry must take at least one of its op's cases (an entry that declines them all would
// never be tested), and each precision of a table must end with a portable entry.
// The aligned warp and fusion tables are walked by test_aligned_isa.cpp, against their portable
// loops bit for bit (their reference is the Python model, through the golden vectors).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "kernels/dispatch.h"
#include "kernels/gemm.h"
#include "kernels/geo.h"
#include "kernels/geo_reference.h"
#include "kernels/isa.h"
#include "kernels/label_conv.h"
#include "kernels/reference.h"
#include "test_geo_model.h"
#include "test_label_conv_case.h"
#include "test_random.h"

namespace occwm::kernels {
namespace {

using occwm::testing::random_vec;

double tolerance(Precision p) { return p == Precision::kBf16 ? 2e-2 : 1e-5; }

double max_rel(const std::vector<float>& got, const std::vector<float>& want) {
  double err = 0.0, scale = 1e-30;
  for (size_t i = 0; i < got.size(); ++i) {
    err = std::max(err, std::abs(static_cast<double>(got[i]) - static_cast<double>(want[i])));
    scale = std::max(scale, std::abs(static_cast<double>(want[i])));
  }
  return err / scale;
}

// Runs `check` (which returns whether the entry took the case) for every entry the CPU has.
template <class Fn>
void walk(const char* op, std::span<const Impl<Fn>> table,
          const std::function<bool(const Impl<Fn>&)>& check) {
  ASSERT_FALSE(table.empty()) << op;
  for (Precision p : {Precision::kFp32, Precision::kBf16}) {
    const Impl<Fn>* last = nullptr;
    for (const Impl<Fn>& e : table)
      if (e.precision == p) last = &e;
    if (last != nullptr) {
      EXPECT_EQ(last->isa, Isa::kPortable) << op << ": no portable fallback";
    }
  }
  for (const Impl<Fn>& e : table) {
    if (!isa_supported(e.isa)) continue;
    SCOPED_TRACE(std::string(op) + " / " + e.name);
    EXPECT_TRUE(check(e)) << "the entry took none of the op's cases";
  }
}

TEST(KernelTable, Gemm) {
  walk<GemmFn>("gemm", gemm_table(), [](const Impl<GemmFn>& e) {
    struct Shape {
      int rows, in, out;
    };
    for (const Shape s : {Shape{37, 64, 12}, Shape{101, 130, 144}, Shape{9, 600, 40}}) {
      const auto x = random_vec(static_cast<size_t>(s.rows) * s.in, 1);
      const auto w = random_vec(static_cast<size_t>(s.out) * s.in, 2);
      const auto b = random_vec(s.out, 3);
      const auto want = ref::linear(x, s.in, w.data(), b.data(), s.out);
      const PackedWeights pw = pack_nk(w, s.out, s.in, b);
      const PackedMatrix pm = pw.view();
      const float* seg[1] = {x.data()};
      std::vector<float> y(want.size(), -7.0f);
      GemmCall c;
      c.m = s.rows;
      c.seg = seg;
      c.nseg = 1;
      c.seg_len = s.in;
      c.a = Rows::dense(s.in);
      c.b = &pm;
      c.out = y.data();
      c.o = Rows::dense(s.out);
      if (e.precision == Precision::kBf16 && !bf16_applies(c)) continue;
      Exec ex;
      ex.isa = e.isa;
      ex.bf16 = e.precision == Precision::kBf16;
      if (!e.fn(c, ex)) return false;
      EXPECT_LT(max_rel(y, want), tolerance(e.precision)) << s.rows << "x" << s.in << "x" << s.out;
    }
    return true;
  });
}

TEST(KernelTable, Silu) {
  walk<SiluFn>("silu_row", silu_table(), [](const Impl<SiluFn>& e) {
    auto x = random_vec(1001, 107, -30.0f, 30.0f);
    auto want = x;
    ref::silu(want);
    if (!e.fn(x.data(), static_cast<long>(x.size()))) return false;
    EXPECT_LT(max_rel(x, want), tolerance(e.precision));
    return true;
  });
}

TEST(KernelTable, GeoEmbed) {
  walk<GeoEmbedFn>("geo_embed", geo_embed_table(), [](const Impl<GeoEmbedFn>& e) {
    const int nx = 13, ny = 11, nz = 9;
    const auto labels = testing::random_geo_labels(nx * ny * nz, 5);
    const GeoWarp w = testing::yaw_warp(17.0, 1.3, -0.7, 0.4);
    const testing::GeoEmbedTestTables t;
    const auto f = ref::geo_features(labels.data(), nx, ny, nz, 255, w);
    const auto want = ref::geo_project(f, t.code_embed.data(), t.e, nullptr, nullptr, t.w_in.data(),
                                       t.b_in.data(), t.c);
    const GeoEmbedTables tab = t.view();
    std::vector<std::uint8_t> code(labels.size(), 99);
    std::vector<float> h(want.size(), -1.0f);
    const GeoEmbedArgs a{labels.data(), nx, ny, nz, 255, &w, &tab, nullptr, code.data(), h.data()};
    if (!e.fn(0, nx, a)) return false;
    EXPECT_EQ(code, f.code);
    EXPECT_LT(max_rel(h, want), tolerance(e.precision));
    return true;
  });
}

TEST(KernelTable, Depthwise3d) {
  walk<DepthwiseFn>("depthwise3d", depthwise_table(), [](const Impl<DepthwiseFn>& e) {
    bool took = false;
    struct Case {
      int channels, k, dilation;
    };
    // 16 channels, 3 taps: the c16k3 entries' shape; 5 channels and 5 taps: theirs declines.
    for (const Case cs : {Case{16, 3, 1}, Case{16, 3, 2}, Case{5, 3, 1}, Case{16, 5, 1}}) {
      const int nx = 9, ny = 8, nz = 14, c = cs.channels, taps = cs.k * cs.k * cs.k;
      const auto in = random_vec(static_cast<size_t>(nx) * ny * nz * c, 11);
      const auto w = random_vec(static_cast<size_t>(c) * taps, 12);  // [tap][channel]
      std::vector<float> channel_major(w.size());
      for (int ch = 0; ch < c; ++ch)
        for (int tap = 0; tap < taps; ++tap) channel_major[ch * taps + tap] = w[tap * c + ch];
      const auto want =
          ref::depthwise3d(in, nx, ny, nz, c, channel_major.data(), cs.k, cs.dilation);
      std::vector<float> out(want.size(), -1.0f);
      const DepthwiseArgs a{in.data(), nx, ny, nz, c, w.data(), cs.k, cs.dilation, out.data()};
      if (!e.fn(0, nx, a)) continue;
      took = true;
      EXPECT_LT(max_rel(out, want), tolerance(e.precision))
          << c << " channels, k " << cs.k << ", dilation " << cs.dilation;
    }
    return took;
  });
}

TEST(KernelTable, LabelConv) {
  walk<LabelConvFn>("label_conv", label_conv_table(), [](const Impl<LabelConvFn>& e) {
    bool took = false;
    // cout 32: the AVX-512 entry's shape; 12: it declines.
    for (const int cout : {32, 12}) {
      const label_conv_case::Shape s{9, 7, 12, 3, 5, cout, 3};
      const auto labels = label_conv_case::random_labels(s, 21, false);
      const auto embed = random_vec(static_cast<size_t>(s.rows) * s.dim, 22);
      const auto w = random_vec(static_cast<size_t>(cout) * s.depth * s.dim * 9, 23);
      const auto b = random_vec(cout, 24);
      const ref::Image want = label_conv_case::reference(s, labels, embed, w, b);
      const LabelConv c = fold_label_conv(w, b, cout, s.depth, s.dim, embed, s.rows, s.k);
      std::vector<std::uint16_t> runs(static_cast<size_t>(label_conv_run_slots(s.h, s.w, s.depth)));
      std::vector<std::uint16_t> counts(static_cast<size_t>(s.h) * s.w);
      std::vector<float> buf(static_cast<size_t>(s.h) * s.w * cout, 0.0f);
      const FeatureMap out{buf.data(), s.h, s.w, 0, cout, cout};
      label_conv(c, labels.data(), runs.data(), counts.data(), out, Exec{});  // the runs
      std::fill(buf.begin(), buf.end(), -1.0f);
      if (!e.fn(c, 0, s.h, runs.data(), counts.data(), out)) continue;
      took = true;
      EXPECT_LT(max_rel(buf, want.v), tolerance(e.precision)) << "cout " << cout;
    }
    return took;
  });
}

TEST(KernelTable, CellAttention) {
  walk<AttentionFn>("cell_attention", attention_table(), [](const Impl<AttentionFn>& e) {
    bool took = false;
    const float slopes[4] = {0.25f, 0.0625f, 0.015625f, 0.00390625f};
    // head_dim 16: the AVX-512 entry's shape; 8: it declines.
    for (const int hd : {16, 8}) {
      const int cells = 30, heads = 3, n = 5, dim = heads * hd;
      const auto q = random_vec(static_cast<size_t>(cells) * dim, 60);
      std::vector<std::vector<float>> k, v;
      std::vector<const float*> kp, vp;
      for (int j = 0; j < n; ++j) {
        k.push_back(random_vec(static_cast<size_t>(cells) * dim, 61 + j));
        v.push_back(random_vec(static_cast<size_t>(cells) * dim, 100 + j));
      }
      for (int j = 0; j < n; ++j) {
        kp.push_back(k[j].data());
        vp.push_back(v[j].data());
      }
      const auto want = ref::attention(q, k, v, cells, heads, hd, slopes);
      std::vector<float> out(want.size(), -1.0f);
      const AttentionArgs a{heads, hd, q.data(), kp.data(), vp.data(), n, slopes, out.data()};
      if (!e.fn(0, cells, a)) continue;
      took = true;
      EXPECT_LT(max_rel(out, want), tolerance(e.precision)) << "head_dim " << hd;
    }
    return took;
  });
}

TEST(KernelTable, BestInRows) {
  walk<BestInRowsFn>("best_in_rows", best_in_rows_table(), [](const Impl<BestInRowsFn>& e) {
    bool took = false;
    // n 32: the AVX-512 entry's shape; 17: it declines. Row 3 holds a NaN (the sequential
    // scan's answer is the contract: a comparison with NaN is false).
    for (const int n : {32, 17}) {
      const int rows = 40;
      auto s = random_vec(static_cast<size_t>(rows) * n, 70);
      s[3 * n + 5] = std::numeric_limits<float>::quiet_NaN();
      for (const bool max : {true, false}) {
        std::vector<float> signed_scores = s;
        if (!max)
          for (float& x : signed_scores) x = -x;
        auto want = ref::argmax_rows(signed_scores, n);
        const float* row3 = s.data() + 3 * n;
        int best = 0;
        for (int j = 1; j < n; ++j)
          if (max ? row3[j] > row3[best] : row3[j] < row3[best]) best = j;
        want[3] = best;
        std::vector<std::int32_t> out(rows, -5);
        if (!e.fn(0, rows, n, s.data(), max, out.data())) continue;
        took = true;
        EXPECT_EQ(out, want) << "n " << n << (max ? " argmax" : " argmin");
      }
    }
    return took;
  });
}

TEST(KernelTable, ClassifyLabels) {
  walk<ClassifyFn>("classify_voxels", classify_labels_table(), [](const Impl<ClassifyFn>& e) {
    const int cells = 20, depth = 6, dim = 16, classes = 13;
    const auto f = random_vec(static_cast<size_t>(cells) * depth * dim, 80);
    const auto w = random_vec(static_cast<size_t>(classes) * dim, 81);
    const auto b = random_vec(classes, 82);
    const auto logits = ref::linear(f, dim, w.data(), b.data(), classes);  // per voxel
    const auto want = ref::argmax_rows(logits, classes);
    std::vector<std::uint8_t> labels(static_cast<size_t>(cells) * depth, 200);
    const ClassifyArgs a{depth,       dim,      classes,  f.data(),
                         depth * dim, w.data(), b.data(), labels.data()};
    if (!e.fn(0, cells, a)) return false;
    for (size_t v = 0; v < labels.size(); ++v) {
      if (labels[v] == want[v]) continue;
      const float* l = logits.data() + v * classes;
      EXPECT_LT(labels[v], classes) << "voxel " << v;
      if (labels[v] >= classes) continue;
      EXPECT_LT(std::abs(l[labels[v]] - l[want[v]]), 1e-4f) << "voxel " << v;
    }
    return true;
  });
}

}  // namespace
}  // namespace occwm::kernels
