// The golden small model with a roboocc-geo head of deterministic pseudo-random weights, built in
// memory (no file), for the geometry head's engine tests. Test-only.
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "kernels/geo.h"

#include "occwm/model.h"
#include "occwm/model_graph.h"
#include "occwm/session.h"
#include "test_golden_model.h"

namespace occwm::testing {

struct GeoWeights {
  bool token_input = false;
  bool zero_out = false;  // proj_out = 0: the head forecasts exactly pose-warp
  float prior_scale = 2.0f;
  std::vector<int> dilations{1, 2, 4};
  // format 1.2 (defaults: a 1.1 head)
  int history = 1;
  bool soft_prior = false;
  float empty_scale = 1.0f;
  bool unknown_only = false;
  bool rollout_feedback = true;
};

// The shipped default's kind of head: 16 frames, soft prior, head on unknown voxels only.
inline GeoWeights history_head(int history = 16) {
  GeoWeights o;
  o.history = history;
  o.soft_prior = true;
  o.empty_scale = 0.8f;
  o.unknown_only = true;
  o.rollout_feedback = false;
  return o;
}

inline float geo_rand(std::uint64_t& h, float scale) {
  h = h * 6364136223846793005ull + 1442695040888963407ull;
  const double u = static_cast<double>(h >> 11) / static_cast<double>(1ull << 53);  // [0, 1)
  return static_cast<float>((2.0 * u - 1.0) * static_cast<double>(scale));
}

// The embedding tables of a 16-channel head folded from pseudo-random weights (code embedding
// of width 8, the 14-bin histogram, the 3 offsets), as prepare() folds them.
struct GeoEmbedTestTables {
  std::vector<float> code_embed, w_in, b_in, code_tab, hist_tab, off_w;
  int c = 16, e = 8, in = 8 + 14 + 3;
  GeoEmbedTestTables() {
    std::uint64_t h = 7;
    code_embed.resize(14 * e);
    w_in.resize(static_cast<std::size_t>(c) * in);
    b_in.resize(c);
    for (auto& x : code_embed) x = geo_rand(h, 1.0f);
    for (auto& x : w_in) x = geo_rand(h, 0.5f);
    for (auto& x : b_in) x = geo_rand(h, 0.2f);
    code_tab.resize(14 * c);
    hist_tab.resize(14 * c);
    off_w.resize(3 * c);
    for (int k = 0; k < 14; ++k)
      for (int o = 0; o < c; ++o) {
        double s = static_cast<double>(b_in[o]);
        for (int d = 0; d < e; ++d)
          s += static_cast<double>(w_in[o * in + d]) * static_cast<double>(code_embed[k * e + d]);
        code_tab[k * c + o] = static_cast<float>(s);
        hist_tab[k * c + o] = w_in[o * in + e + k];
      }
    for (int a = 0; a < 3; ++a)
      for (int o = 0; o < c; ++o) off_w[a * c + o] = w_in[o * in + e + 14 + a];
  }
  kernels::GeoEmbedTables view() const {
    return {c, code_tab.data(), hist_tab.data(), off_w.data(), nullptr};
  }
};

// Random source labels: `empty_pct` % empty, 10 % unknown (255) when empty_pct = 70 (the rest
// up to 80 %), the others classes 1..11.
inline std::vector<std::uint8_t> random_geo_labels(int n, unsigned seed, unsigned empty_pct = 70) {
  std::mt19937 rng(seed);
  std::vector<std::uint8_t> l(static_cast<std::size_t>(n));
  for (auto& v : l) {
    const auto r = rng() % 100;
    v = r < empty_pct ? 0 : r < 80 ? 255 : static_cast<std::uint8_t>(1 + rng() % 11);
  }
  return l;
}

// A yaw of `deg` degrees and a translation of (tx, ty, tz) voxels.
inline kernels::GeoWarp yaw_warp(double deg, double tx, double ty, double tz) {
  const double a = deg * 3.14159265358979323846 / 180.0;
  kernels::GeoWarp w;
  w.r[0][0] = std::cos(a);
  w.r[0][1] = -std::sin(a);
  w.r[1][0] = std::sin(a);
  w.r[1][1] = std::cos(a);
  w.t[0] = tx;
  w.t[1] = ty;
  w.t[2] = tz;
  return w;
}

inline std::shared_ptr<const ModelGraph> geo_graph(const GeoWeights& o = {}) {
  auto base = golden_graph("small").graph;
  auto g = std::make_shared<ModelGraph>(*base);
  struct Storage {
    std::shared_ptr<const void> base;
    std::vector<std::vector<float>> tensors;
  };
  auto st = std::make_shared<Storage>();
  st->base = base->storage;
  st->tensors.reserve(64);
  std::uint64_t h = 0x243f6a8885a308d3ull;
  auto make = [&](std::vector<std::int64_t> shape, float scale, const char* name) {
    std::int64_t n = 1;
    for (auto d : shape) n *= d;
    auto& v = st->tensors.emplace_back(static_cast<std::size_t>(n));
    for (auto& x : v) x = geo_rand(h, scale);
    TensorView t;
    t.data = v.data();
    t.shape = std::move(shape);
    t.name = name;
    return t;
  };
  const int c = 16, e = 8, codes = GeoHeadGraph::kNumCodes, classes = 12;
  GeoHeadGraph& geo = g->geo;
  geo.hidden = c;
  geo.embed_dim = e;
  geo.token_input = o.token_input;
  geo.code_embed = make({codes, e}, 1.0f, "code_embed.weight");
  if (o.token_input) geo.token_embed = make({classes, e}, 1.0f, "token_embed.weight");
  const int in = e * (o.token_input ? 2 : 1) + codes + 3;
  geo.proj_in = {in, c, make({c, in}, 0.4f, "proj_in.weight"), make({c}, 0.2f, "proj_in.bias")};
  for (int d : o.dilations) {
    GeoBlock b;
    b.depthwise = {c, 3, d, make({c, 1, 3, 3, 3}, 0.3f, "convs.weight")};
    b.pointwise = {c, c, make({c, c}, 0.3f, "points.weight"), make({c}, 0.1f, "points.bias")};
    geo.blocks.push_back(std::move(b));
  }
  geo.proj_out = {c, classes, make({classes, c}, o.zero_out ? 0.0f : 0.6f, "proj_out.weight"),
                  make({classes}, o.zero_out ? 0.0f : 0.3f, "proj_out.bias")};
  geo.prior_scale = o.prior_scale;
  geo.history = o.history;
  geo.prior = o.soft_prior ? GeoHeadGraph::Prior::kSoft : GeoHeadGraph::Prior::kNearest;
  geo.empty_scale = o.empty_scale;
  geo.head_unknown_only = o.unknown_only;
  geo.rollout_feedback = o.rollout_feedback;
  g->has_geo_head = true;
  g->storage = st;
  return g;
}

// Session params that run the world model on any geometry head: a warp-only head's default
// session runs without it (SessionParams::world_model unset), and these tests compare the
// tokens of its forecasts too.
inline SessionParams with_world(int threads = 1) {
  SessionParams p;
  p.threads = threads;
  p.world_model = true;
  return p;
}

inline std::shared_ptr<const Model> geo_model(const GeoWeights& o = {}) {
  return Model::from_graph(geo_graph(o));
}

}  // namespace occwm::testing
