// Inference engine micro- and step benchmarks (docs/runtime.md "GEMM measurement").
//
//   BM_Peak/<isa>           the instruction set's peak on one core: 12 (avx2) or 16 chains of
//                           independent multiply-adds (0 = avx2 fma, 1 = avx512 fma, 2 =
//                           AVX512_BF16 vdpbf16ps, 2 bf16 products per fp32 lane, 3 =
//                           AVX512_VNNI vpdpbusd, 4 uint8 x int8 per int32 lane), the measured
//                           peak the kernels are compared with (docs/benchmarks.md "Kernels").
//   BM_Conv/<shape>/<impl>  one conv of the models' dominant shapes as a GEMM: impl = each
//                           entry of the GEMM's dispatch table (kernels/dispatch.h
//                           gemm_table(): avx512, avx2, portable, avx512_bf16, bf16_portable;
//                           bf16 = bf16 operands, fp32 sums), then eigen = im2col + Eigen GEMM
//                           (Eigen's own kernel, EIGEN_DONT_PARALLELIZE, built with this
//                           binary's flags) and reference = the plain reference loop.
//   BM_Step/<preset>/<threads>/<what>/<bf16>  a Session call on golden-weight models:
//                           what 0 = observe (commits the previous frame's world step, then
//                           tokenises), 1 = predict (tokens only), 2 = predict (decoded
//                           labels), 3 = rollout of 6 decoded steps; after 16 frames of history;
//                           bf16 1 = Precision::kBf16.
//   BM_AlignedInputs/<isa>/<history>  the aligned model's history warp (kernels::aligned_inputs)
//                           on its 60 x 60 x 36 grid, 13 classes: a room of boxes seen from a
//                           robot moving ~1.1 voxels a frame; isa 0 = portable, 2 = avx512.
//   BM_ConvInt8/<shape>/<impl>  the same convs through the int8 GEMM's table (gemm_int8.h):
//                           uint8 inputs, int8 weights per output channel, int32 sums.
// Counters: GFLOP/s for the convs (2 x MACs; GOP/s for int8), ms per call for the steps.
#define EIGEN_DONT_PARALLELIZE 1
#include <benchmark/benchmark.h>

#include <immintrin.h>
#include <Eigen/Core>
#include <memory>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "engine/session_state.h"
#include "kernels/aligned.h"
#include "kernels/conv.h"
#include "kernels/dispatch.h"
#include "kernels/gemm.h"
#include "kernels/gemm_int8.h"
#include "kernels/isa.h"
#include "kernels/reference.h"
#include "occwm/model_graph.h"
#include "occwm/session.h"

#if __has_include("test_golden_model.h")
#include "test_golden_model.h"
#include "test_session_util.h"
#define OCCWM_BENCH_STEPS 1
#endif

namespace {

using namespace occwm;
using namespace occwm::kernels;

struct ConvShape {
  const char* name;
  int h, cin, cout, kt, k;
};

// The shapes that dominate the models (30x30 world grid, 60x60 / 30x30 tokenizer).
constexpr ConvShape kShapes[] = {
    {"paper_short_conv1_3x7x7_c64", 30, 64, 64, 3, 7},  // K = 9408, N = 64
    {"small_short_conv1_3x7x7_c32", 30, 32, 32, 3, 7},  // K = 4704, N = 32
    {"paper_tok_full_3x3_c128", 60, 128, 128, 1, 3},    // K = 1152, N = 128
    {"paper_tok_half_3x3_c256", 30, 256, 256, 1, 3},    // K = 2304, N = 256
    {"small_tok_full_3x3_c32", 60, 32, 32, 1, 3},       // K = 288, N = 32
    {"paper_head_1x1_64to512", 30, 64, 512, 1, 1},      // K = 64, N = 512
};

std::vector<float> random_vec(size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<float> v(n);
  for (float& x : v) x = u(rng);
  return v;
}

// Independent accumulators hide the latency (4 cycles for an FMA, 6 for vdpbf16ps) on two pipes:
// 12 ymm (AVX2 has 16 registers), 16 zmm.
__attribute__((target("avx2,fma"))) void peak_avx2(benchmark::State& state) {
  __m256 acc[12];
  for (int i = 0; i < 12; ++i) acc[i] = _mm256_set1_ps(static_cast<float>(i));
  const __m256 x = _mm256_set1_ps(0.999f), y = _mm256_set1_ps(1e-3f);
  for (auto _ : state) {
    for (int r = 0; r < 1000; ++r)
      for (int i = 0; i < 12; ++i) acc[i] = _mm256_fmadd_ps(x, acc[i], y);
    benchmark::DoNotOptimize(acc);
  }
  state.counters["GFLOP/s"] =
      benchmark::Counter(1000.0 * 12 * 8 * 2, benchmark::Counter::kIsIterationInvariantRate,
                         benchmark::Counter::kIs1000);
}

__attribute__((target("avx512f,fma"))) void peak_avx512(benchmark::State& state) {
  __m512 acc[16];
  for (int i = 0; i < 16; ++i) acc[i] = _mm512_set1_ps(static_cast<float>(i));
  const __m512 x = _mm512_set1_ps(0.999f), y = _mm512_set1_ps(1e-3f);
  for (auto _ : state) {
    for (int r = 0; r < 1000; ++r)
      for (int i = 0; i < 16; ++i) acc[i] = _mm512_fmadd_ps(x, acc[i], y);
    benchmark::DoNotOptimize(acc);
  }
  state.counters["GFLOP/s"] =
      benchmark::Counter(1000.0 * 16 * 16 * 2, benchmark::Counter::kIsIterationInvariantRate,
                         benchmark::Counter::kIs1000);
}

__attribute__((target("avx512f,avx512bf16"))) void peak_avx512_bf16(benchmark::State& state) {
  __m512 acc[16];
  for (int i = 0; i < 16; ++i) acc[i] = _mm512_set1_ps(static_cast<float>(i));
  const __m512bh x = _mm512_cvtne2ps_pbh(_mm512_set1_ps(1e-3f), _mm512_set1_ps(1e-3f));
  for (auto _ : state) {
    for (int r = 0; r < 1000; ++r)
      for (int i = 0; i < 16; ++i) acc[i] = _mm512_dpbf16_ps(acc[i], x, x);
    benchmark::DoNotOptimize(acc);
  }
  // Each fp32 lane takes two products and their sum: 4 flops.
  state.counters["GFLOP/s"] =
      benchmark::Counter(1000.0 * 16 * 16 * 4, benchmark::Counter::kIsIterationInvariantRate,
                         benchmark::Counter::kIs1000);
}

__attribute__((target("avx512f,avx512vnni"))) void peak_avx512_vnni(benchmark::State& state) {
  __m512i acc[16];
  for (int i = 0; i < 16; ++i) acc[i] = _mm512_set1_epi32(i);
  const __m512i x = _mm512_set1_epi8(3);
  for (auto _ : state) {
    for (int r = 0; r < 1000; ++r)
      for (int i = 0; i < 16; ++i) acc[i] = _mm512_dpbusd_epi32(acc[i], x, x);
    benchmark::DoNotOptimize(acc);
  }
  // Each int32 lane takes four uint8 x int8 products and their sum: 8 ops.
  state.counters["GOP/s"] =
      benchmark::Counter(1000.0 * 16 * 16 * 8, benchmark::Counter::kIsIterationInvariantRate,
                         benchmark::Counter::kIs1000);
}

void BM_Peak(benchmark::State& state) {
  switch (state.range(0)) {
    case 0:
      if (!isa_supported(Isa::kAvx2)) return state.SkipWithError("no avx2 on this CPU");
      return peak_avx2(state);
    case 1:
      if (!isa_supported(Isa::kAvx512)) return state.SkipWithError("no avx512 on this CPU");
      return peak_avx512(state);
    case 2:
      if (!avx512_bf16_supported()) return state.SkipWithError("no AVX512_BF16 on this CPU");
      return peak_avx512_bf16(state);
    default:
      if (!avx512_vnni_supported()) return state.SkipWithError("no AVX512_VNNI on this CPU");
      return peak_avx512_vnni(state);
  }
}
BENCHMARK(BM_Peak)->DenseRange(0, 3)->Unit(benchmark::kMicrosecond)->MinTime(0.3);

// One conv of kShapes[shape] through `entry` of gemm_table(), or (entry null) `other`: Eigen or
// the reference loop.
enum class ConvOther { kEigen, kReference };

void conv_bench(benchmark::State& state, int shape, const Impl<GemmFn>* entry, ConvOther other) {
  const ConvShape& s = kShapes[shape];
  const int pad = s.k / 2;
  const long m = static_cast<long>(s.h) * s.h, k = static_cast<long>(s.cin) * s.kt * s.k * s.k;
  const auto w = random_vec(static_cast<size_t>(s.cout) * k, 1);
  const auto b = random_vec(s.cout, 2);
  std::vector<std::vector<float>> frames;
  std::vector<FeatureMap> maps;
  for (int t = 0; t < s.kt; ++t) {
    frames.push_back(random_vec(static_cast<size_t>(map_floats(s.h, s.h, pad, s.cin)), 3 + t));
    maps.push_back({frames.back().data(), s.h, s.h, pad, s.cin, s.cin});
  }
  std::vector<float> out(static_cast<size_t>(m) * s.cout);
  const FeatureMap om{out.data(), s.h, s.h, 0, s.cout, s.cout};
  if (entry != nullptr) {
    const bool bf16 = entry->precision == kernels::Precision::kBf16;
    if (!isa_supported(entry->isa) ||
        (bf16 && entry->isa == Isa::kAvx512 && !avx512_bf16_supported())) {
      state.SkipWithError("ISA not supported on this CPU");
      return;
    }
    const PackedWeights pw = pack_conv(w, b, s.cout, s.cin, s.kt, s.k, s.k);
    // bf16 as a session runs it: the inputs rounded once into the arena's scratch
    std::vector<std::uint16_t> scratch(static_cast<size_t>(s.kt) * maps[0].span_floats());
    // The session's ISA and precision select the entry: the table's first of that ISA (or
    // portable) and precision, which is `entry` itself for every entry of gemm_table().
    Exec exec{1, entry->isa, bf16};
    if (bf16) {
      exec.bf16_scratch = scratch.data();
      exec.bf16_scratch_len = static_cast<long>(scratch.size());
    }
    for (auto _ : state) {
      conv(pw.view(), s.kt, s.k, s.k, 1, pad, maps.data(), om, nullptr, Act::kNone, exec);
      benchmark::DoNotOptimize(out.data());
    }
  } else if (other == ConvOther::kEigen) {
    // im2col (rows = output pixels, K in (t, kx, ky, c) order) then one Eigen GEMM.
    Eigen::MatrixXf cols(k, m);  // column-major: one column per pixel
    Eigen::MatrixXf wt(s.cout, k);
    for (int o = 0; o < s.cout; ++o)
      for (long r = 0; r < k; ++r) wt(o, r) = w[static_cast<size_t>(o) * k + r];
    Eigen::MatrixXf res(s.cout, m);
    for (auto _ : state) {
      for (int x = 0; x < s.h; ++x)
        for (int y = 0; y < s.h; ++y) {
          float* col = cols.data() + (static_cast<long>(x) * s.h + y) * k;
          for (int t = 0; t < s.kt; ++t)
            for (int dx = 0; dx < s.k; ++dx)
              for (int dy = 0; dy < s.k; ++dy) {
                const float* src = maps[t].at(x + dx - pad, y + dy - pad);
                std::copy(src, src + s.cin, col);
                col += s.cin;
              }
        }
      res.noalias() = wt * cols;
      benchmark::DoNotOptimize(res.data());
    }
  } else {
    if (s.kt * s.k * s.k * s.cin * s.cout > 64 * 64 * 9 * 4) {
      state.SkipWithError("reference loop too slow for this shape");
      return;
    }
    ref::Image in(s.h, s.h, s.cin);
    in.v = random_vec(in.v.size(), 3);
    for (auto _ : state) {
      auto r = ref::conv2d(in, w.data(), b.data(), s.cout, s.k, 1, pad);
      benchmark::DoNotOptimize(r.v.data());
    }
  }
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * static_cast<double>(m * k * s.cout),
                                                 benchmark::Counter::kIsIterationInvariantRate,
                                                 benchmark::Counter::kIs1000);
}

// BM_Conv/<shape>/<impl> for every entry of the GEMM's table, then eigen and reference.
bool register_conv() {
  for (int s = 0; s < static_cast<int>(std::size(kShapes)); ++s) {
    const std::string base = std::string("BM_Conv/") + kShapes[s].name + "/";
    for (const Impl<GemmFn>& e : gemm_table())
      benchmark::RegisterBenchmark((base + e.name).c_str(), conv_bench, s, &e, ConvOther::kEigen)
          ->Unit(benchmark::kMillisecond)
          ->MinTime(0.3);
    for (const auto& [name, other] :
         {std::pair{"eigen", ConvOther::kEigen}, std::pair{"reference", ConvOther::kReference}})
      benchmark::RegisterBenchmark((base + name).c_str(), conv_bench, s, nullptr, other)
          ->Unit(benchmark::kMillisecond)
          ->MinTime(0.3);
  }
  return true;
}
const bool kConvRegistered = register_conv();

// The same convs through the int8 GEMM (kernels/gemm_int8.h; not yet used by the engine): the
// input frames quantised to uint8 maps of the same layout in each timed call, one segment per
// (t, kx, ky) tap as conv() builds them, weights int8 per output channel. GOP/s as the convs'
// GFLOP/s.
void conv_int8_bench(benchmark::State& state, int shape, const Impl<GemmInt8Fn>* entry) {
  const ConvShape& s = kShapes[shape];
  if (!isa_supported(entry->isa) || (entry->isa == Isa::kAvx512 && !avx512_vnni_supported())) {
    state.SkipWithError("ISA not supported on this CPU");
    return;
  }
  const int pad = s.k / 2, m = s.h * s.h;
  const long k = static_cast<long>(s.kt) * s.k * s.k * s.cin;
  const auto w = random_vec(static_cast<size_t>(k) * s.cout, 1);
  const auto b = random_vec(static_cast<size_t>(s.cout), 2);
  const PackedInt8 pw = pack_int8_nk(w, s.cout, static_cast<int>(k), b);
  const int pwid = s.h + 2 * pad;
  std::vector<std::vector<float>> inputs;
  std::vector<std::vector<std::uint8_t>> frames;
  for (int t = 0; t < s.kt; ++t) {
    inputs.push_back(random_vec(static_cast<size_t>(pwid) * pwid * s.cin, 3 + t));
    frames.emplace_back(inputs.back().size());
  }
  std::vector<const std::uint8_t*> seg;
  for (int t = 0; t < s.kt; ++t)
    for (int dx = 0; dx < s.k; ++dx)
      for (int dy = 0; dy < s.k; ++dy)
        seg.push_back(frames[static_cast<size_t>(t)].data() +
                      (static_cast<long>(dx) * pwid + dy) * s.cin);
  std::vector<float> out(static_cast<size_t>(m) * s.cout);
  Int8GemmCall c;
  c.m = m;
  c.seg = seg.data();
  c.nseg = static_cast<int>(seg.size());
  c.seg_len = s.cin;
  c.a = {s.cin, s.h, 1, pwid, 0};  // output pixel (x, y) reads from padded pixel (x, y) + tap
  c.b = &pw;
  c.a_scale = 1.0f / 127.0f;
  c.a_zero = 128;
  c.out = out.data();
  c.o = Rows::dense(s.cout);
  const Exec exec{1, entry->isa, false};
  for (auto _ : state) {
    // The inputs quantised in the loop, as the bf16 conv rounds its inputs once per call.
    for (int t = 0; t < s.kt; ++t)
      quantize_u8(inputs[static_cast<size_t>(t)].data(),
                  static_cast<long>(inputs[static_cast<size_t>(t)].size()), 127.0f, 128,
                  frames[static_cast<size_t>(t)].data(), exec);
    entry->fn(c, exec);
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["GOP/s"] = benchmark::Counter(2.0 * static_cast<double>(m * k * s.cout),
                                               benchmark::Counter::kIsIterationInvariantRate,
                                               benchmark::Counter::kIs1000);
}

bool register_conv_int8() {
  for (int s = 0; s < static_cast<int>(std::size(kShapes)); ++s)
    for (const Impl<GemmInt8Fn>& e : gemm_int8_table()) {
      if (e.isa == Isa::kPortable && kShapes[s].cin * kShapes[s].cout > 64 * 64) continue;
      benchmark::RegisterBenchmark(
          (std::string("BM_ConvInt8/") + kShapes[s].name + "/" + e.name).c_str(), conv_int8_bench,
          s, &e)
          ->Unit(benchmark::kMillisecond)
          ->MinTime(0.3);
    }
  return true;
}
const bool kConvInt8Registered = register_conv_int8();

void BM_AlignedInputs(benchmark::State& state) {
  const Isa isa = state.range(0) == 2 ? Isa::kAvx512 : Isa::kPortable;
  const int history = static_cast<int>(state.range(1));
  if (!isa_supported(isa)) {
    state.SkipWithError("ISA not supported on this CPU");
    return;
  }
  AlignedShape s;
  s.nx = 60;
  s.ny = 60;
  s.nz = 36;
  s.classes = 13;
  const long voxels = static_cast<long>(s.nx) * s.ny * s.nz;
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> cls(1, 12), pos(0, 59), len(2, 14);
  std::vector<std::vector<std::uint8_t>> frames(static_cast<size_t>(history));
  std::vector<GeoSource> src;
  for (int i = 0; i < history; ++i) {
    auto& lab = frames[static_cast<size_t>(i)];
    lab.assign(static_cast<size_t>(voxels), 0);
    for (long v = 0; v < voxels; ++v)  // the floor and what lies beyond the view: unknown
      if (v % s.nz < 2 || (v / (s.ny * s.nz)) > 50) lab[static_cast<size_t>(v)] = 255;
    for (int b = 0; b < 30; ++b) {
      const int c = cls(rng), x0 = pos(rng), y0 = pos(rng), z0 = pos(rng) % 30;
      const int lx = len(rng), ly = len(rng), lz = len(rng);
      for (int x = x0; x < std::min(60, x0 + lx); ++x)
        for (int y = y0; y < std::min(60, y0 + ly); ++y)
          for (int z = z0; z < std::min(36, z0 + lz); ++z)
            lab[static_cast<size_t>((x * 60 + y) * 36 + z)] = static_cast<std::uint8_t>(c);
    }
    GeoWarp w;
    w.t[0] = -1.1 * (i + 1);
    w.t[1] = 0.35 * (i + 1);
    w.t[2] = 0.3 * std::sin(i);
    src.push_back({lab.data(), w});
  }
  std::vector<float> features(static_cast<size_t>(s.cells_x()) * s.cells_y() * s.features());
  std::vector<float> prior(static_cast<size_t>(voxels) * s.classes),
      known(static_cast<size_t>(voxels));
  Exec e;
  e.isa = isa;
  const AlignedPrior rule{0.8f, 0.01f, true};
  for (auto _ : state) {
    aligned_inputs(src.data(), history, s, rule, features.data(), prior.data(), known.data(), e);
    benchmark::DoNotOptimize(prior.data());
  }
  state.SetLabel(std::string(isa_name(isa)));
}
BENCHMARK(BM_AlignedInputs)
    ->ArgsProduct({{0, 2}, {16, 32}})
    ->Unit(benchmark::kMillisecond)
    ->MinTime(0.5);

#if defined(OCCWM_BENCH_STEPS)
void BM_Step(benchmark::State& state) {
  using namespace occwm::testing;
  const char* preset = state.range(0) == 0 ? "small" : "paper";
  const int threads = static_cast<int>(state.range(1));
  const int what = static_cast<int>(state.range(2));
  const occwm::Precision precision =
      state.range(3) == 1 ? occwm::Precision::kBf16 : occwm::Precision::kFp32;
  static std::map<std::string, std::shared_ptr<const Model>> models;
  auto& m = models[preset];
  if (!m) m = Model::from_graph(golden_graph(preset).graph);
  Session s(m, {threads, 0, KernelIsa::kAuto, precision});
  Forecast f(*m, 6, false);
  for (int t = 0; t < 16; ++t) s.observe(stream_labels(t), stream_pose(t));  // full history
  const auto labels = stream_labels(16);
  std::vector<FramePose> future;
  for (int j = 0; j < 6; ++j) future.push_back(stream_pose(17 + j));
  ForecastBuffers tokens_only{{}, {}, std::span(f.tokens).subspan(0, 900), {}};
  ForecastBuffers decoded{
      std::span(f.labels).subspan(0, static_cast<size_t>(m->voxel_count())), {}, {}, {}};
  int next = 16;
  for (auto _ : state) {
    switch (what) {
      case 0:
        s.observe(labels, stream_pose(next++));
        break;
      case 1:
        s.predict(stream_pose(17), tokens_only);
        break;
      case 2:
        s.predict(stream_pose(17), decoded);
        break;
      default:
        s.rollout(future, f.buffers());
        break;
    }
  }
  state.SetLabel(std::string(preset) + " " + kernel_isa_name(s.isa()) + " " +
                 precision_name(s.precision()));
}
BENCHMARK(BM_Step)
    ->ArgsProduct({{0, 1}, {1, 2}, {0, 1, 2, 3}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->MinTime(1.0);
#endif

}  // namespace

BENCHMARK_MAIN();
