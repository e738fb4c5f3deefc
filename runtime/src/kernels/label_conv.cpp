#include "kernels/label_conv.h"

#include <stdexcept>
#include <string>

#include "kernels/dispatch.h"
#include "kernels/ops_avx512.h"
#include "kernels/parallel.h"

namespace occwm::kernels {

LabelConv fold_label_conv(std::span<const float> weight, std::span<const float> bias, int cout,
                          int depth, int dim, std::span<const float> class_embed, int rows, int k) {
  if (cout < 1 || depth < 1 || dim < 1 || rows < 1 || k < 1 || k % 2 == 0)
    throw std::invalid_argument("label conv: bad shape");
  if (static_cast<long>(rows) * (depth + 1) >= kLabelConvNoStart)
    throw std::invalid_argument("label conv: " + std::to_string(rows) + " classes x " +
                                std::to_string(depth) + " heights do not fit the run encoding");
  const long cin = static_cast<long>(depth) * dim, taps = static_cast<long>(k) * k;
  if (static_cast<long>(weight.size()) != cout * cin * taps ||
      static_cast<long>(bias.size()) != cout ||
      static_cast<long>(class_embed.size()) != static_cast<long>(rows) * dim)
    throw std::invalid_argument("label conv: tensor sizes do not match the shape");
  LabelConv c;
  c.k = k;
  c.depth = depth;
  c.rows = rows;
  c.cout = cout;
  c.bias.assign(bias.begin(), bias.end());
  c.prefix.assign(static_cast<std::size_t>(taps * rows * (depth + 1) * cout), 0.0f);
  std::vector<double> sum(static_cast<std::size_t>(cout));
  for (int t = 0; t < taps; ++t) {
    for (int r = 0; r < rows; ++r) {
      std::fill(sum.begin(), sum.end(), 0.0);
      for (int z = 0; z < depth; ++z) {
        for (int o = 0; o < cout; ++o) {
          double tz = 0.0;
          for (int d = 0; d < dim; ++d) {
            const long ci = static_cast<long>(z) * dim + d;
            tz += static_cast<double>(weight[(o * cin + ci) * taps + t]) *
                  static_cast<double>(class_embed[static_cast<std::size_t>(r) * dim + d]);
          }
          sum[o] += tz;
          c.prefix[(c.row(t, r, z + 1)) * cout + o] = static_cast<float>(sum[o]);
        }
      }
    }
  }
  return c;
}

namespace {

// The runs of one pixel's column: (end, start) prefix rows, start kLabelConvNoStart at z = 0.
int column_runs(const std::uint8_t* lab, int depth, int rows, std::uint16_t* runs) noexcept {
  const int unknown = rows - 1;
  int n = 0, a = 0;
  int r = lab[0] == 255 ? unknown : lab[0];
  for (int z = 1; z <= depth; ++z) {
    const int next = z == depth ? -1 : (lab[z] == 255 ? unknown : lab[z]);
    if (next == r) continue;
    const int base = r * (depth + 1);
    runs[2 * n] = static_cast<std::uint16_t>(base + z);
    runs[2 * n + 1] = static_cast<std::uint16_t>(a == 0 ? kLabelConvNoStart : base + a);
    ++n;
    a = z;
    r = next;
  }
  return n;
}

bool label_conv_portable(const LabelConv& c, int x0, int x1, const std::uint16_t* runs,
                         const std::uint16_t* counts, const FeatureMap& out) noexcept {
  const int half = c.k / 2, cout = c.cout;
  const long tap_rows = static_cast<long>(c.rows) * (c.depth + 1);
  for (int x = x0; x < x1; ++x) {
    for (int y = 0; y < out.w; ++y) {
      float* o = out.at(x, y);
      for (int j = 0; j < cout; ++j) o[j] = c.bias[j];
      for (int i = 0; i < c.k; ++i) {
        const int sx = x + i - half;
        if (sx < 0 || sx >= out.h) continue;
        for (int l = 0; l < c.k; ++l) {
          const int sy = y + l - half;
          if (sy < 0 || sy >= out.w) continue;
          const long pixel = static_cast<long>(sx) * out.w + sy;
          const float* tab = c.prefix.data() + (i * c.k + l) * tap_rows * cout;
          const std::uint16_t* run = runs + pixel * c.depth * 2;
          for (int n = 0; n < counts[pixel]; ++n) {
            const float* end = tab + static_cast<long>(run[2 * n]) * cout;
            for (int j = 0; j < cout; ++j) o[j] += end[j];
            if (run[2 * n + 1] == kLabelConvNoStart) continue;
            const float* start = tab + static_cast<long>(run[2 * n + 1]) * cout;
            for (int j = 0; j < cout; ++j) o[j] -= start[j];
          }
        }
      }
    }
  }
  return true;
}

constexpr Impl<LabelConvFn> kLabelConv[] = {
    {Isa::kAvx512, Precision::kFp32, "avx512", avx512::label_conv_rows},
    {Isa::kPortable, Precision::kFp32, "portable", label_conv_portable},
};

}  // namespace

std::span<const Impl<LabelConvFn>> label_conv_table() noexcept { return kLabelConv; }

void label_conv(const LabelConv& c, const std::uint8_t* labels, std::uint16_t* runs,
                std::uint16_t* counts, const FeatureMap& out, const Exec& exec) noexcept {
  const int h = out.h, w = out.w, depth = c.depth;
  parallel_ranges(
      h, exec.threads,
      [&](int x0, int x1) {
        for (long p = static_cast<long>(x0) * w; p < static_cast<long>(x1) * w; ++p)
          counts[p] = static_cast<std::uint16_t>(
              column_runs(labels + p * depth, depth, c.rows, runs + p * depth * 2));
      },
      static_cast<long>(h) * w * depth);
  const long work = static_cast<long>(h) * w * c.k * c.k * c.cout;  // at least a run per tap
  parallel_ranges(
      h, exec.threads,
      [&](int x0, int x1) {
        run_first(label_conv_table(), exec.isa, Precision::kFp32, c, x0, x1, runs, counts, out);
      },
      work);
}

}  // namespace occwm::kernels
