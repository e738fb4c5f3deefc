// Micro-benchmarks of the data path: sequence encode/decode and metric accumulation.
// Run: ./build/benchmarks/bench_io [--benchmark_format=json]
#include <benchmark/benchmark.h>

#include <random>

#include "occwm/classes.h"
#include "occwm/metrics.h"
#include "occwm/sequence.h"

namespace {

occwm::Sequence structured_sequence(int frames) {
  occwm::Sequence s;
  s.classes = occwm::default_classes();
  const auto& g = s.grid;
  std::mt19937 rng(5);
  for (int t = 0; t < frames; ++t) {
    occwm::Frame f;
    f.index = static_cast<std::uint32_t>(t);
    f.labels.assign(g.voxel_count(), occwm::kUnknown);
    f.in_view.assign(g.voxel_count(), 0);
    for (int i = 0; i < g.dims[0]; ++i)
      for (int j = 8; j < g.dims[1]; ++j)
        for (int k = 1; k < g.dims[2]; ++k) {
          const auto idx = g.index(i, j, k);
          f.labels[idx] =
              k == 1 ? 2 : (rng() % 50 == 0 ? static_cast<std::uint8_t>(1 + rng() % 11) : 0);
          f.in_view[idx] = (i + t) % 60 < 30;
        }
    s.frames.push_back(std::move(f));
  }
  return s;
}

void BM_EncodeSequence(benchmark::State& state) {
  const auto s = structured_sequence(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(occwm::encode_sequence(s));
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_EncodeSequence)->Arg(10)->Unit(benchmark::kMillisecond);

void BM_DecodeSequence(benchmark::State& state) {
  const auto bytes = occwm::encode_sequence(structured_sequence(static_cast<int>(state.range(0))));
  for (auto _ : state) benchmark::DoNotOptimize(occwm::decode_sequence(bytes));
  state.SetItemsProcessed(state.iterations() * state.range(0));
  state.counters["bytes_per_frame"] =
      static_cast<double>(bytes.size()) / static_cast<double>(state.range(0));
}
BENCHMARK(BM_DecodeSequence)->Arg(10)->Unit(benchmark::kMillisecond);

void BM_ConfusionAdd(benchmark::State& state) {
  const auto s = structured_sequence(2);
  occwm::Confusion c;
  for (auto _ : state) {
    c.add(s.frames[0].labels, s.frames[1].labels);
    benchmark::DoNotOptimize(c);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(s.grid.voxel_count()));
}
BENCHMARK(BM_ConfusionAdd);

}  // namespace

BENCHMARK_MAIN();
