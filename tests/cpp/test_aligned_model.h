// The golden small model's world layers turned into a roboocc-aligned model of deterministic
// pseudo-random input and head weights, built in memory (no file), for the aligned model's
// engine tests. Test-only.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "occwm/model.h"
#include "occwm/model_graph.h"
#include "test_geo_model.h"
#include "test_golden_model.h"

namespace occwm::testing {

struct AlignedWeights {
  bool prior_known = true;
  int fusion_hidden = 8;  // 0: no fusion MLP
  bool zero_out = false;  // unpool and fusion_out = 0: the world model adds nothing
  int history = 16;
  std::vector<int> fusion_dilations;  // voxel-context blocks on the fusion's hidden layer
};

inline std::shared_ptr<const ModelGraph> aligned_graph(const AlignedWeights& o = {}) {
  auto base = golden_graph("small").graph;
  auto g = std::make_shared<ModelGraph>(*base);
  struct Storage {
    std::shared_ptr<const void> base;
    std::vector<std::vector<float>> tensors;
  };
  auto st = std::make_shared<Storage>();
  st->base = base->storage;
  st->tensors.reserve(16);
  std::uint64_t h = 0x13198a2e03707344ull;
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
  const int k = 13, pool = 2, c = g->world.dim;
  const auto grid = g->tokenizer.grid;
  TokenizerGraph t;  // the grid and classes only
  t.grid = grid;
  t.num_classes = k;
  t.unknown_label = 255;
  t.token_hw = {grid[0] / pool, grid[1] / pool};
  t.codebook_size = t.code_dim = 0;
  g->tokenizer = t;
  g->has_tokenizer = false;
  g->info.classes.push_back({12, "person", {255, 30, 150}});
  g->world.codebook_size = g->world.code_dim = 0;
  g->world.token_table = {};
  g->world.head_proj = {};
  AlignedGraph& a = g->aligned;
  a.num_classes = k;
  a.pool = pool;
  a.history = o.history;
  a.prior_known = o.prior_known;
  const int features = 2 * (k + 2) * grid[2], per_cell = pool * pool * grid[2] * k;
  a.embed = {features, c, make({c, features}, 0.2f, "embed.weight"), make({c}, 0.1f, "embed.bias")};
  const float out = o.zero_out ? 0.0f : 1.0f;
  a.unpool = {c, per_cell, make({per_cell, c}, 0.5f * out, "unpool.weight"),
              make({per_cell}, 0.5f * out, "unpool.bias")};
  a.prior_scale = 1.8f;
  a.has_fusion = o.fusion_hidden > 0;
  if (a.has_fusion) {
    const int in = 2 * k + (o.prior_known ? 1 : 0), hid = o.fusion_hidden;
    a.fusion_in = {in, hid, make({hid, in}, 0.4f, "fuse_in.weight"),
                   make({hid}, 0.1f, "fuse_in.bias")};
    a.fusion_out = {hid, k, make({k, hid}, 0.4f * out, "fuse_out.weight"),
                    make({k}, 0.1f * out, "fuse_out.bias")};
    for (int d : o.fusion_dilations) {
      GeoBlock b;
      b.depthwise = {hid, 3, d, make({hid, 1, 3, 3, 3}, 0.3f, "fuse_convs.weight")};
      b.pointwise = {hid, hid, make({hid, hid}, 0.3f, "fuse_points.weight"),
                     make({hid}, 0.1f, "fuse_points.bias")};
      a.fusion_blocks.push_back(std::move(b));
    }
  }
  g->has_aligned = true;
  g->storage = st;
  return g;
}

inline std::shared_ptr<const Model> aligned_model(const AlignedWeights& o = {}) {
  return Model::from_graph(aligned_graph(o));
}

}  // namespace occwm::testing
