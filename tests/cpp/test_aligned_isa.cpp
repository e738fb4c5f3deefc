// The aligned history warp on AVX-512 (kernels/aligned_avx512.cpp; every entry of its dispatch
// table) against the portable loop
// (kernels/aligned.cpp), bit for bit: a grid whose column is not a multiple of the eight lanes,
// sources turned in yaw and pitch (fractional corners, class boundaries), one shifted off the
// grid, one wholly outside it, one with a NaN pose, and thread counts; every entry of the voxel
// finish's table (the fusion MLP inside it or given) against its portable loop.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "kernels/aligned.h"
#include "kernels/dispatch.h"
#include "kernels/isa.h"

namespace occwm::testing {
namespace {

using kernels::AlignedShape;
using kernels::Exec;
using kernels::GeoSource;
using kernels::GeoWarp;

constexpr int kNx = 22, kNy = 18, kNz = 21, kClasses = 13;

AlignedShape shape() { return {kNx, kNy, kNz, kClasses}; }  // unknown 255, pool 2

// Boxes of classes over empty space, unknown slabs: large uniform regions and their boundaries.
std::vector<std::uint8_t> scene(std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<std::uint8_t> lab(static_cast<std::size_t>(kNx) * kNy * kNz, 0);
  std::uniform_int_distribution<int> cls(1, kClasses - 1), pos(0, kNx - 1), len(1, 8);
  for (int b = 0; b < 24; ++b) {
    const int c = b % 5 == 0 ? 255 : cls(rng);
    const int x0 = pos(rng), y0 = pos(rng) % kNy, z0 = pos(rng) % kNz;
    const int lx = len(rng), ly = len(rng), lz = len(rng);
    for (int x = x0; x < std::min(kNx, x0 + lx); ++x)
      for (int y = y0; y < std::min(kNy, y0 + ly); ++y)
        for (int z = z0; z < std::min(kNz, z0 + lz); ++z)
          lab[(static_cast<std::size_t>(x) * kNy + y) * kNz + z] = static_cast<std::uint8_t>(c);
  }
  return lab;
}

GeoWarp turned(double yaw, double pitch, double tx, double ty, double tz) {
  // R = Rz(yaw) Ry(pitch), about the grid's centre, then shifted by t (voxels).
  const double cy = std::cos(yaw), sy = std::sin(yaw), cp = std::cos(pitch), sp = std::sin(pitch);
  const double r[3][3] = {{cy * cp, -sy, cy * sp}, {sy * cp, cy, sy * sp}, {-sp, 0.0, cp}};
  const double c[3] = {kNx / 2.0, kNy / 2.0, kNz / 2.0}, t[3] = {tx, ty, tz};
  GeoWarp w;
  for (int a = 0; a < 3; ++a) {
    double rc = 0.0;
    for (int b = 0; b < 3; ++b) {
      w.r[a][b] = r[a][b];
      rc += r[a][b] * c[b];
    }
    w.t[a] = c[a] - rc + t[a];
  }
  return w;
}

struct Out {
  std::vector<float> features, prior, known;
};

Out run(const std::vector<GeoSource>& src, kernels::Isa isa, int threads, bool known_prior) {
  const AlignedShape s = shape();
  Out o;
  o.features.assign(static_cast<std::size_t>(s.cells_x()) * s.cells_y() * s.features(), -1.0f);
  o.prior.assign(static_cast<std::size_t>(kNx) * kNy * kNz * kClasses, -1.0f);
  o.known.assign(static_cast<std::size_t>(kNx) * kNy * kNz, -1.0f);
  Exec e;
  e.isa = isa;
  e.threads = threads;
  const kernels::AlignedPrior rule{0.8f, 0.01f, known_prior};
  kernels::aligned_inputs(src.data(), static_cast<int>(src.size()), s, rule, o.features.data(),
                          o.prior.data(), o.known.data(), e);
  return o;
}

// Every entry of the warp's dispatch table (kernels/dispatch.h) the CPU has.
TEST(AlignedIsa, EveryWarpEntryEqualsThePortableLoop) {
  std::vector<std::vector<std::uint8_t>> frames;
  for (std::uint32_t f = 0; f < 7; ++f) frames.push_back(scene(11 + f));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  GeoWarp nan_pose;
  nan_pose.t[1] = nan;
  const std::vector<GeoWarp> warps = {
      GeoWarp{},                           // identity: every corner on a voxel centre
      turned(0.3, 0.0, 0.4, -0.7, 0.25),   // yaw
      turned(-1.1, 0.05, 2.3, 1.9, -0.6),  // yaw and pitch: z varies along the column
      turned(0.0, 0.0, 9.5, -6.25, 3.0),   // shifted partly off the grid
      turned(0.2, 0.0, 400.0, 0.0, 0.0),   // wholly outside
      nan_pose,
      turned(3.0, -0.1, -0.3, 0.2, 0.45)};
  std::vector<GeoSource> src;
  for (std::size_t i = 0; i < warps.size(); ++i) src.push_back({frames[i].data(), warps[i]});
  for (bool known : {false, true})
    for (std::size_t count : {std::size_t{1}, std::size_t{3}, src.size()}) {
      SCOPED_TRACE("sources " + std::to_string(count) + (known ? ", known prior" : ""));
      const std::vector<GeoSource> use(src.begin(), src.begin() + static_cast<long>(count));
      const Out portable = run(use, kernels::Isa::kPortable, 1, known);
      for (const auto& entry : kernels::aligned_inputs_table()) {
        if (!kernels::isa_supported(entry.isa)) continue;
        for (int threads : {1, 2}) {
          const Out vec = run(use, entry.isa, threads, known);
          EXPECT_EQ(vec.features, portable.features) << entry.name;
          EXPECT_EQ(vec.prior, portable.prior) << entry.name;
          EXPECT_EQ(vec.known, portable.known) << entry.name;
        }
      }
    }
}

// Every entry of aligned_finish's table against the portable entry, bit for bit (logits and
// labels): the ablation, no fusion, a given fusion output, the MLP in the finish (16 and 7 hidden
// units, with and without the class mass), the residual gate (powers 2 and 0.5), labels over
// fewer classes than the logits, NaN logits, 1 and 2 threads.
TEST(AlignedIsa, FinishEqualsThePortableLoopOnEveryIsa) {
  const AlignedShape s = shape();
  const long voxels = static_cast<long>(kNx) * kNy * kNz;
  std::mt19937 rng(11);
  std::normal_distribution<float> g(0.0f, 1.0f);
  const auto random = [&](std::size_t n, float scale) {
    std::vector<float> v(n);
    for (float& x : v) x = scale * g(rng);
    return v;
  };
  auto decoded = random(static_cast<std::size_t>(voxels) * kClasses, 2.0f);
  decoded[7 * kClasses + 3] = std::numeric_limits<float>::quiet_NaN();
  for (int c = 0; c < kClasses; ++c) decoded[9 * kClasses + c] = 1.0f;  // ties
  const auto prior = random(static_cast<std::size_t>(voxels) * kClasses, 3.0f);
  std::vector<float> known(static_cast<std::size_t>(voxels));
  std::uniform_real_distribution<float> u(-0.2f, 1.2f);  // clamped to [0, 1] by the gate
  for (float& m : known) m = u(rng);
  const auto fout = random(static_cast<std::size_t>(voxels) * kClasses, 1.0f);
  struct Case {
    const char* name;
    bool ablation;
    int hidden;  // 0: no fusion
    bool given, known_input;
    float gate;
    int label_classes;
  };
  const Case cases[] = {
      {"ablation", true, 0, false, false, 0.0f, kClasses},
      {"no fusion", false, 0, false, false, 0.0f, kClasses},
      {"given output", false, 16, true, true, 0.0f, kClasses},
      {"mlp 16 with m", false, 16, false, true, 0.0f, kClasses},
      {"mlp 7", false, 7, false, false, 0.0f, kClasses},
      {"mlp 16, gate 2", false, 16, false, true, 2.0f, kClasses},
      {"given, gate 0.5, 12 labels", false, 16, true, true, 0.5f, 12},
      {"no fusion, gate 2", false, 0, false, false, 2.0f, kClasses},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    kernels::AlignedFusion f;
    std::vector<float> w_in, b_in, w_out, b_out;
    if (c.hidden > 0) {
      f.hidden = c.hidden;
      f.known_input = c.known_input;
      w_in = random(static_cast<std::size_t>(c.hidden) * f.inputs(kClasses), 0.4f);
      b_in = random(static_cast<std::size_t>(c.hidden), 0.2f);
      w_out = random(static_cast<std::size_t>(kClasses) * c.hidden, 0.4f);
      b_out = random(static_cast<std::size_t>(kClasses), 0.2f);
      f.w_in = w_in.data();
      f.b_in = b_in.data();
      f.w_out = w_out.data();
      f.b_out = b_out.data();
      if (c.given) f.output = fout.data();
    }
    const auto finish = [&](Exec e, std::vector<float>& logits, std::vector<std::uint8_t>& labels) {
      logits.assign(static_cast<std::size_t>(voxels) * kClasses, -9.0f);
      labels.assign(static_cast<std::size_t>(voxels), 99);
      kernels::aligned_finish(c.ablation ? nullptr : decoded.data(), prior.data(), known.data(), s,
                              1.75f, c.gate, c.hidden > 0 ? &f : nullptr, c.label_classes,
                              logits.data(), labels.data(), e);
    };
    std::vector<float> want_logits, got_logits;
    std::vector<std::uint8_t> want_labels, got_labels;
    finish(Exec{}, want_logits, want_labels);
    int taken = 0;
    for (const auto& entry : kernels::aligned_finish_table()) {
      if (!kernels::isa_supported(entry.isa)) continue;
      for (int threads : {1, 2}) {
        Exec e;
        e.isa = entry.isa;
        e.threads = threads;
        finish(e, got_logits, got_labels);
        ++taken;
        // NaN logits compare unequal: compare the bytes.
        EXPECT_EQ(
            std::memcmp(got_logits.data(), want_logits.data(), sizeof(float) * want_logits.size()),
            0)
            << entry.name << ", " << threads << " threads";
        EXPECT_EQ(got_labels, want_labels) << entry.name << ", " << threads << " threads";
      }
    }
    EXPECT_GE(taken, 2);
  }
}

}  // namespace
}  // namespace occwm::testing
