// Label-conv test shapes, scene-like label columns and the dense reference (the class embedding
// followed by the plain conv), shared by test_label_conv.cpp and the kernel table test.
#pragma once

#include <algorithm>
#include <cstdint>
#include <random>
#include <vector>

#include "kernels/reference.h"

namespace occwm::kernels::label_conv_case {

struct Shape {
  int h, w, depth, dim, rows, cout, k;
};

// Columns of runs (as in a scene: a few spans of one class, unknown included) or, with
// `scattered`, an independent label per voxel. Label rows - 1 is written as 255 (unknown).
inline std::vector<std::uint8_t> random_labels(const Shape& s, unsigned seed, bool scattered) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> row(0, s.rows - 1), len(1, std::max(1, s.depth / 3));
  auto label = [&](int r) { return static_cast<std::uint8_t>(r == s.rows - 1 ? 255 : r); };
  std::vector<std::uint8_t> v(static_cast<size_t>(s.h) * s.w * s.depth);
  for (size_t p = 0; p < v.size() / s.depth; ++p) {
    std::uint8_t* col = v.data() + p * s.depth;
    for (int z = 0; z < s.depth;) {
      const int n = scattered ? 1 : std::min(len(rng), s.depth - z);
      const std::uint8_t l = label(row(rng));
      for (int i = 0; i < n; ++i) col[z + i] = l;
      z += n;
    }
  }
  return v;
}

inline ref::Image reference(const Shape& s, const std::vector<std::uint8_t>& labels,
                            const std::vector<float>& embed, const std::vector<float>& w,
                            const std::vector<float>& b) {
  ref::Image in(s.h, s.w, s.depth * s.dim);
  for (int x = 0; x < s.h; ++x)
    for (int y = 0; y < s.w; ++y)
      for (int z = 0; z < s.depth; ++z) {
        const std::uint8_t l = labels[(static_cast<size_t>(x) * s.w + y) * s.depth + z];
        const int r = l == 255 ? s.rows - 1 : l;
        for (int d = 0; d < s.dim; ++d) in.at(x, y, z * s.dim + d) = embed[r * s.dim + d];
      }
  return ref::conv2d(in, w.data(), b.data(), s.cout, s.k, 1, s.k / 2);
}

}  // namespace occwm::kernels::label_conv_case
