// The encoder's conv_in over the class embedding, folded into prefix tables (kernels/label_conv.h),
// against the embedding followed by the plain reference conv.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <stdexcept>
#include <vector>

#include "kernels/isa.h"
#include "kernels/label_conv.h"
#include "kernels/reference.h"
#include "test_label_conv_case.h"
#include "test_random.h"

namespace occwm::kernels {
namespace {

using label_conv_case::random_labels;
using label_conv_case::reference;
using label_conv_case::Shape;
using occwm::testing::random_vec;

std::vector<float> run(const LabelConv& c, const Shape& s, const std::vector<std::uint8_t>& labels,
                       int pad, Exec e) {
  std::vector<std::uint16_t> runs(static_cast<size_t>(label_conv_run_slots(s.h, s.w, s.depth)));
  std::vector<std::uint16_t> counts(static_cast<size_t>(s.h) * s.w);
  FeatureMap out{nullptr, s.h, s.w, pad, s.cout, s.cout};
  std::vector<float> buf(static_cast<size_t>(out.span_floats()), 0.0f);
  out.data = buf.data();
  label_conv(c, labels.data(), runs.data(), counts.data(), out, e);
  // the border stays zero
  for (int x = -pad; x < s.h + pad; ++x)
    for (int y = -pad; y < s.w + pad; ++y)
      if (x < 0 || y < 0 || x >= s.h || y >= s.w) {
        for (int j = 0; j < s.cout; ++j) EXPECT_EQ(out.at(x, y)[j], 0.0f);
      }
  std::vector<float> v;
  for (int x = 0; x < s.h; ++x)
    for (int y = 0; y < s.w; ++y) v.insert(v.end(), out.at(x, y), out.at(x, y) + s.cout);
  return v;
}

TEST(LabelConv, EqualsTheConvOverTheEmbeddedLabels) {
  // the small preset's conv_in; a width the vector kernel leaves to the portable loop; the
  // paper preset's width with a 1x1 kernel; a 5x5 kernel over a shallow grid
  for (const Shape s : {Shape{12, 10, 36, 4, 13, 32, 3}, Shape{7, 9, 5, 8, 4, 20, 3},
                        Shape{6, 5, 3, 8, 13, 128, 1}, Shape{9, 8, 10, 3, 6, 48, 5}}) {
    const auto embed = random_vec(static_cast<size_t>(s.rows) * s.dim, 31);
    const auto w =
        random_vec(static_cast<size_t>(s.cout) * s.depth * s.dim * s.k * s.k, 32, -0.3f, 0.3f);
    const auto b = random_vec(s.cout, 33);
    const LabelConv c = fold_label_conv(w, b, s.cout, s.depth, s.dim, embed, s.rows, s.k);
    for (const bool scattered : {false, true}) {
      const auto labels = random_labels(s, 34, scattered);
      const ref::Image want = reference(s, labels, embed, w, b);
      const std::vector<float> portable = run(c, s, labels, 1, {1, Isa::kPortable});
      double err = 0.0, scale = 1e-30;
      for (size_t i = 0; i < portable.size(); ++i) {
        err = std::max(err,
                       std::abs(static_cast<double>(portable[i]) - static_cast<double>(want.v[i])));
        scale = std::max(scale, std::abs(static_cast<double>(want.v[i])));
      }
      EXPECT_LT(err / scale, 1e-5) << "cout " << s.cout << " k " << s.k;
      // every ISA and thread count sums in the same order: the same bits
      for (Isa isa : {Isa::kAvx2, Isa::kAvx512}) {
        if (!isa_supported(isa)) continue;
        for (int threads : {1, 3})
          EXPECT_EQ(run(c, s, labels, 2, {threads, isa}), portable)
              << isa_name(isa) << " cout " << s.cout << " " << threads << " threads";
      }
    }
  }
}

TEST(LabelConv, UniformColumnsAndTheGridEdge) {
  // every voxel one class: a single run per column, no subtraction
  const Shape s{5, 4, 7, 2, 3, 16, 3};
  const auto embed = random_vec(6, 41);
  const auto w = random_vec(static_cast<size_t>(16) * 14 * 9, 42);
  const auto b = random_vec(16, 43);
  const LabelConv c = fold_label_conv(w, b, s.cout, s.depth, s.dim, embed, s.rows, s.k);
  for (std::uint8_t l : {std::uint8_t{0}, std::uint8_t{1}, std::uint8_t{255}}) {
    const std::vector<std::uint8_t> labels(static_cast<size_t>(s.h) * s.w * s.depth, l);
    const ref::Image want = reference(s, labels, embed, w, b);
    for (Isa isa : {Isa::kPortable, Isa::kAvx512}) {
      if (!isa_supported(isa)) continue;
      const std::vector<float> got = run(c, s, labels, 1, {1, isa});
      for (size_t i = 0; i < got.size(); ++i)
        ASSERT_NEAR(got[i], want.v[i], 1e-5) << "label " << int{l} << " at " << i;
    }
  }
}

TEST(LabelConv, FoldRefusesShapesItCannotEncode) {
  const auto w = random_vec(static_cast<size_t>(4) * 2 * 9, 1);
  const auto b = random_vec(4, 2);
  const auto e = random_vec(2, 3);
  EXPECT_NO_THROW(fold_label_conv(w, b, 4, 2, 1, e, 2, 3));
  EXPECT_THROW(fold_label_conv(w, b, 4, 2, 1, e, 2, 2), std::invalid_argument);  // even kernel
  EXPECT_THROW(fold_label_conv(w, b, 4, 1, 1, e, 2, 3), std::invalid_argument);  // sizes
  // 13 classes x 6000 heights overflow the 16-bit run encoding
  const auto big = random_vec(static_cast<size_t>(6000), 4);
  const auto e13 = random_vec(13, 5);
  EXPECT_THROW(fold_label_conv(big, std::vector<float>(1, 0.0f), 1, 6000, 1, e13, 13, 1),
               std::invalid_argument);
}

}  // namespace
}  // namespace occwm::kernels
