// The aligned world model's kernels (kernels/aligned.h) against the reference's golden vectors
// (tests/golden/aligned/kernels.safetensors, occwm.golden_aligned): the history warp into the
// next grid (cell features, the vote's log prior) for one and three sources, the voxel finish
// (logits, labels over all 13 classes and over the first 12; with the fusion MLP), and
// thread-count invariance.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "engine/geo_exec.h"
#include "kernels/aligned.h"
#include "test_golden_model.h"
#include "test_safetensors.h"

namespace occwm::testing {
namespace {

using kernels::AlignedShape;
using kernels::Exec;
using kernels::GeoSource;

constexpr int kNx = 8, kNy = 6, kNz = 4, kClasses = 13;
constexpr float kVoxel = 0.08f, kEmptyScale = 0.8f, kEps = 0.01f, kPriorScale = 1.75f;

const StFile& golden() {
  static const StFile f = read_safetensors(golden_dir() / "aligned" / "kernels.safetensors");
  return f;
}

FramePose pose_of(const std::vector<float>& m, std::size_t at) {
  FramePose p;
  for (std::size_t i = 0; i < 16; ++i) p.grid_to_world[i] = static_cast<double>(m[at * 16 + i]);
  return p;
}

AlignedShape shape() { return {kNx, kNy, kNz, kClasses}; }  // unknown 255, pool 2

struct Inputs {
  std::vector<float> features, prior, known;
};

const std::vector<std::uint8_t>& source_labels() {  // (3, X, Y, Z), frame 0 the newest
  static const std::vector<std::uint8_t> lab = [] {
    const auto v = golden().at("labels").values();
    std::vector<std::uint8_t> out;
    for (double x : v) out.push_back(static_cast<std::uint8_t>(x));
    return out;
  }();
  return lab;
}

Inputs run_inputs(int count, int threads, bool prior_known = false) {
  const auto& g = golden();
  const auto& lab = source_labels();
  const auto poses = g.at("grid_to_world").floats();
  const FramePose next = pose_of(g.at("next_grid_to_world").floats(), 0);
  const int n = kNx * kNy * kNz;
  std::vector<GeoSource> src;
  for (int i = 0; i < count; ++i)
    src.push_back({lab.data() + static_cast<std::ptrdiff_t>(i) * n,
                   engine::geo_warp(pose_of(poses, static_cast<std::size_t>(i)), next, kVoxel)});
  const AlignedShape s = shape();
  Inputs out;
  out.features.assign(static_cast<std::size_t>(s.cells_x()) * s.cells_y() * s.features(), -1.0f);
  out.prior.assign(static_cast<std::size_t>(n) * kClasses, -1.0f);
  out.known.assign(static_cast<std::size_t>(n), -1.0f);
  Exec e;
  e.threads = threads;
  const kernels::AlignedPrior rule{kEmptyScale, kEps, prior_known};
  kernels::aligned_inputs(src.data(), count, s, rule, out.features.data(), out.prior.data(),
                          out.known.data(), e);
  return out;
}

// max |ref - got| between a reference (K, voxels) and a runtime (voxels, K) array.
// The golden fusion MLP with the class-mass input (fusion_known.in, fusion.out), owning its
// weights; `f` points into them.
struct GoldenFusion {
  std::vector<float> w_in = golden().at("fusion_known.in.weight").floats();
  std::vector<float> b_in = golden().at("fusion.in.bias").floats();
  std::vector<float> w_out = golden().at("fusion.out.weight").floats();
  std::vector<float> b_out = golden().at("fusion.out.bias").floats();
  kernels::AlignedFusion f;
  GoldenFusion() {
    f.hidden = static_cast<int>(b_in.size());
    f.known_input = true;
    f.w_in = w_in.data();
    f.b_in = b_in.data();
    f.w_out = w_out.data();
    f.b_out = b_out.data();
  }
  GoldenFusion(const GoldenFusion&) = delete;
  GoldenFusion& operator=(const GoldenFusion&) = delete;
};

double worst_channels_last(const std::vector<float>& ref, const std::vector<float>& got, int n) {
  double worst = 0.0;
  for (int c = 0; c < kClasses; ++c)
    for (int v = 0; v < n; ++v)
      worst = std::max(
          worst, static_cast<double>(std::fabs(ref[static_cast<std::size_t>(c * n + v)] -
                                               got[static_cast<std::size_t>(v * kClasses + c)])));
  return worst;
}

// Voxels whose label differs from the reference's.
int labels_differing(const std::vector<double>& ref, const std::vector<std::uint8_t>& got) {
  int differ = 0;
  for (std::size_t v = 0; v < got.size(); ++v) differ += static_cast<int>(ref[v]) != got[v];
  return differ;
}

TEST(AlignedKernels, InputsMatchTheReference) {
  const AlignedShape s = shape();
  const int codes = s.codes(), cx = s.cells_x(), cy = s.cells_y();
  for (int count : {1, 3}) {
    SCOPED_TRACE("sources " + std::to_string(count));
    const Inputs got = run_inputs(count, 1);
    // features: reference (2 (K + 2), X', Y', Z); runtime cells x F, F index ch * Z + z.
    const auto ref_f = golden().at("features_" + std::to_string(count)).floats();
    ASSERT_EQ(ref_f.size(), got.features.size());
    double worst = 0.0;
    for (int ch = 0; ch < 2 * codes; ++ch)
      for (int x = 0; x < cx; ++x)
        for (int y = 0; y < cy; ++y)
          for (int z = 0; z < kNz; ++z) {
            const float r = ref_f[static_cast<std::size_t>(((ch * cx + x) * cy + y) * kNz + z)];
            const float v =
                got.features[static_cast<std::size_t>((x * cy + y) * s.features() + ch * kNz + z)];
            worst = std::max(worst, static_cast<double>(std::fabs(r - v)));
          }
    EXPECT_LT(worst, 1e-6);
    // prior: reference (K, X, Y, Z); runtime voxels x K.
    const auto ref_p = golden().at("prior_" + std::to_string(count)).floats();
    ASSERT_EQ(ref_p.size(), got.prior.size());
    const int n = kNx * kNy * kNz;
    worst = 0.0;
    for (int c = 0; c < kClasses; ++c)
      for (int v = 0; v < n; ++v)
        worst = std::max(
            worst,
            static_cast<double>(std::fabs(ref_p[static_cast<std::size_t>(c * n + v)] -
                                          got.prior[static_cast<std::size_t>(v * kClasses + c)])));
    EXPECT_LT(worst, 1e-5);
  }
}

TEST(AlignedKernels, KnownPriorMatchesTheReference) {
  const int n = kNx * kNy * kNz;
  const Inputs got = run_inputs(3, 1, true);
  EXPECT_LT(worst_channels_last(golden().at("prior_known_3").floats(), got.prior, n), 1e-5);
  const auto ref_m = golden().at("known_3").floats();
  ASSERT_EQ(ref_m.size(), got.known.size());
  double worst = 0.0;
  for (std::size_t v = 0; v < ref_m.size(); ++v)
    worst = std::max(worst, static_cast<double>(std::fabs(ref_m[v] - got.known[v])));
  EXPECT_LT(worst, 1e-6);
}

TEST(AlignedKernels, InputsDoNotDependOnTheThreadCount) {
  for (bool known : {false, true}) {
    const Inputs one = run_inputs(3, 1, known);
    const Inputs two = run_inputs(3, 2, known);
    EXPECT_EQ(one.features, two.features);
    EXPECT_EQ(one.prior, two.prior);
    EXPECT_EQ(one.known, two.known);
  }
}

TEST(AlignedKernels, FinishMatchesTheReference) {
  const AlignedShape s = shape();
  const int n = kNx * kNy * kNz;
  const auto decoded = golden().at("decoded").floats();  // (X', Y', 4 Z K) = cells x per-cell
  ASSERT_EQ(decoded.size(),
            static_cast<std::size_t>(s.cells_x()) * s.cells_y() * 4 * kNz * kClasses);
  // The prior as the reference computed it (K, X, Y, Z) -> voxels x K.
  const auto ref_p = golden().at("prior_3").floats();
  std::vector<float> prior(static_cast<std::size_t>(n) * kClasses);
  for (int c = 0; c < kClasses; ++c)
    for (int v = 0; v < n; ++v)
      prior[static_cast<std::size_t>(v * kClasses + c)] =
          ref_p[static_cast<std::size_t>(c * n + v)];
  const auto ref_l = golden().at("logits").floats();
  for (int classes : {13, 12}) {
    SCOPED_TRACE("label classes " + std::to_string(classes));
    std::vector<float> logits(static_cast<std::size_t>(n) * kClasses);
    std::vector<std::uint8_t> labels(static_cast<std::size_t>(n), 255);
    Exec e;
    kernels::aligned_finish(decoded.data(), prior.data(), nullptr, s, kPriorScale, 0.0f, nullptr,
                            classes, logits.data(), labels.data(), e);
    EXPECT_LT(worst_channels_last(ref_l, logits, n), 1e-5);
    EXPECT_EQ(labels_differing(golden().at("labels_" + std::to_string(classes)).values(), labels),
              0);
  }
}

TEST(AlignedKernels, FusionMatchesTheReference) {
  const AlignedShape s = shape();
  const int n = kNx * kNy * kNz;
  const auto& g = golden();
  const auto decoded = g.at("decoded").floats();
  const auto ref_p = g.at("prior_3").floats();
  std::vector<float> prior(static_cast<std::size_t>(n) * kClasses);
  for (int c = 0; c < kClasses; ++c)
    for (int v = 0; v < n; ++v)
      prior[static_cast<std::size_t>(v * kClasses + c)] =
          ref_p[static_cast<std::size_t>(c * n + v)];
  const auto w_in = g.at("fusion.in.weight").floats(), b_in = g.at("fusion.in.bias").floats();
  const auto w_out = g.at("fusion.out.weight").floats(), b_out = g.at("fusion.out.bias").floats();
  kernels::AlignedFusion f;
  f.hidden = static_cast<int>(b_in.size());
  f.w_in = w_in.data();
  f.b_in = b_in.data();
  f.w_out = w_out.data();
  f.b_out = b_out.data();
  std::vector<float> logits(static_cast<std::size_t>(n) * kClasses);
  std::vector<std::uint8_t> labels(static_cast<std::size_t>(n), 255);
  kernels::aligned_finish(decoded.data(), prior.data(), nullptr, s, kPriorScale, 0.0f, &f, kClasses,
                          logits.data(), labels.data(), Exec{});
  EXPECT_LT(worst_channels_last(g.at("logits_fused").floats(), logits, n), 1e-5);
  EXPECT_EQ(labels_differing(g.at("labels_fused_13").values(), labels), 0);

  // prior_known: the runtime's own known prior and class mass, the mass as the last input.
  const Inputs in = run_inputs(3, 1, true);
  const auto w_k = g.at("fusion_known.in.weight").floats();
  f.known_input = true;
  f.w_in = w_k.data();
  kernels::aligned_finish(decoded.data(), in.prior.data(), in.known.data(), s, kPriorScale, 0.0f,
                          &f, kClasses, logits.data(), labels.data(), Exec{});
  EXPECT_LT(worst_channels_last(g.at("logits_fused_known").floats(), logits, n), 1e-4);
  EXPECT_EQ(labels_differing(g.at("labels_fused_known_13").values(), labels), 0);
}

// The engine runs the fusion MLP as GEMMs over the voxels (aligned_fusion_inputs, two linears)
// and gives aligned_finish its output: the same logits as the per-voxel MLP.
TEST(AlignedKernels, GivenFusionOutputEqualsThePerVoxelMlp) {
  const AlignedShape s = shape();
  const int n = kNx * kNy * kNz;
  const auto& g = golden();
  const auto decoded = g.at("decoded").floats();
  const Inputs in = run_inputs(3, 1, true);
  const GoldenFusion fused;
  const kernels::AlignedFusion& f = fused.f;
  const int ni = f.inputs(kClasses), nh = f.hidden;
  std::vector<float> direct(static_cast<std::size_t>(n) * kClasses), given(direct.size());
  std::vector<std::uint8_t> la(static_cast<std::size_t>(n)), lb(la.size());
  kernels::aligned_finish(decoded.data(), in.prior.data(), in.known.data(), s, kPriorScale, 0.0f,
                          &f, kClasses, direct.data(), la.data(), Exec{});
  for (int threads : {1, 2}) {
    Exec e;
    e.threads = threads;
    std::vector<float> x(static_cast<std::size_t>(n) * ni, -1.0f);
    kernels::aligned_fusion_inputs(decoded.data(), in.prior.data(), in.known.data(), s, true,
                                   x.data(), e);
    std::vector<float> out(static_cast<std::size_t>(n) * kClasses);
    for (int v = 0; v < n; ++v) {  // the MLP, in double, on the rows
      const float* row = x.data() + static_cast<std::ptrdiff_t>(v) * ni;
      std::vector<double> h(static_cast<std::size_t>(nh));
      for (int j = 0; j < nh; ++j) {
        double a = static_cast<double>(fused.b_in[static_cast<std::size_t>(j)]);
        for (int i = 0; i < ni; ++i)
          a += static_cast<double>(fused.w_in[static_cast<std::size_t>(j * ni + i)]) *
               static_cast<double>(row[i]);
        h[static_cast<std::size_t>(j)] = a > 0.0 ? a : 0.0;
      }
      for (int c = 0; c < kClasses; ++c) {
        double a = static_cast<double>(fused.b_out[static_cast<std::size_t>(c)]);
        for (int j = 0; j < nh; ++j)
          a += static_cast<double>(fused.w_out[static_cast<std::size_t>(c * nh + j)]) *
               h[static_cast<std::size_t>(j)];
        out[static_cast<std::size_t>(v * kClasses + c)] = static_cast<float>(a);
      }
    }
    kernels::AlignedFusion fo = f;
    fo.output = out.data();
    kernels::aligned_finish(decoded.data(), in.prior.data(), in.known.data(), s, kPriorScale, 0.0f,
                            &fo, kClasses, given.data(), lb.data(), e);
    double worst = 0.0;
    for (std::size_t i = 0; i < given.size(); ++i)
      worst = std::max(worst, static_cast<double>(std::fabs(given[i] - direct[i])));
    EXPECT_LT(worst, 1e-4) << threads << " thread(s)";
    EXPECT_EQ(la, lb);
  }
}

// The residual gate: s prior + (1 - m)^power (decoded (+ fusion)), with the per-voxel MLP and
// without a fusion, against the reference's logits and labels.
TEST(AlignedKernels, GatedFinishMatchesTheReference) {
  const AlignedShape s = shape();
  const int n = kNx * kNy * kNz;
  const auto& g = golden();
  const float power = std::stof(g.metadata.at("gate_power"));
  const auto decoded = g.at("decoded").floats();
  const Inputs in = run_inputs(3, 1, true);
  const GoldenFusion fused;
  const kernels::AlignedFusion& f = fused.f;
  std::vector<float> logits(static_cast<std::size_t>(n) * kClasses);
  std::vector<std::uint8_t> labels(static_cast<std::size_t>(n), 255);
  for (int threads : {1, 2}) {
    Exec e;
    e.threads = threads;
    kernels::aligned_finish(decoded.data(), in.prior.data(), in.known.data(), s, kPriorScale, power,
                            &f, kClasses, logits.data(), labels.data(), e);
    EXPECT_LT(worst_channels_last(g.at("logits_gated_known").floats(), logits, n), 1e-4);
    EXPECT_EQ(labels_differing(g.at("labels_gated_known_13").values(), labels), 0);
    kernels::aligned_finish(decoded.data(), in.prior.data(), in.known.data(), s, kPriorScale, power,
                            nullptr, kClasses, logits.data(), labels.data(), e);
    EXPECT_LT(worst_channels_last(g.at("logits_gated").floats(), logits, n), 1e-4);
    EXPECT_EQ(labels_differing(g.at("labels_gated_13").values(), labels), 0);
  }
  // The gate needs the class mass: without it nothing is written.
  std::fill(labels.begin(), labels.end(), std::uint8_t{255});
  kernels::aligned_finish(decoded.data(), in.prior.data(), nullptr, s, kPriorScale, power, nullptr,
                          kClasses, nullptr, labels.data(), Exec{});
  EXPECT_EQ(std::count(labels.begin(), labels.end(), std::uint8_t{255}), n);
}

TEST(AlignedKernels, AblationIsThePriorAlone) {
  const AlignedShape s = shape();
  const int n = kNx * kNy * kNz;
  const Inputs in = run_inputs(3, 1, true);
  std::vector<float> logits(static_cast<std::size_t>(n) * kClasses);
  std::vector<std::uint8_t> labels(static_cast<std::size_t>(n), 255);
  kernels::aligned_finish(nullptr, in.prior.data(), in.known.data(), s, kPriorScale, 0.0f, nullptr,
                          kClasses, logits.data(), labels.data(), Exec{});
  for (std::size_t i = 0; i < logits.size(); ++i) ASSERT_EQ(logits[i], kPriorScale * in.prior[i]);
}

}  // namespace
}  // namespace occwm::testing
