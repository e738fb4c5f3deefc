// The conversion-time rewrites: BatchNorm -> affine, code norms, the token embedding table.
#include "rewrites.h"

#include <cmath>
#include <cstddef>

#include "occwm/error.h"

namespace occwm::convert {

ChannelAffineValues batch_norm_affine(const std::vector<float>& weight,
                                      const std::vector<float>& bias,
                                      const std::vector<float>& mean, const std::vector<float>& var,
                                      double eps, const std::string& what) {
  ChannelAffineValues a;
  const std::size_t n = weight.size();
  a.scale.resize(n);
  a.shift.resize(n);
  for (std::size_t c = 0; c < n; ++c) {
    const double v = static_cast<double>(var[c]) + eps;
    if (!(v > 0.0) || !std::isfinite(v)) {
      throw FormatError(what + ": running_var[" + std::to_string(c) +
                        "] + eps = " + std::to_string(v) + " is not a positive variance");
    }
    const double scale = static_cast<double>(weight[c]) / std::sqrt(v);
    const double shift = static_cast<double>(bias[c]) - static_cast<double>(mean[c]) * scale;
    a.scale[c] = static_cast<float>(scale);
    a.shift[c] = static_cast<float>(shift);
    if (!std::isfinite(a.scale[c]) || !std::isfinite(a.shift[c])) {
      throw FormatError(what + ": channel " + std::to_string(c) + " gives a non-finite affine");
    }
  }
  return a;
}

std::vector<float> squared_row_norms(const std::vector<float>& m, int rows, int dim) {
  std::vector<float> out(static_cast<std::size_t>(rows));
  for (std::size_t k = 0; k < out.size(); ++k) {
    double s = 0.0;
    for (std::size_t j = 0; j < static_cast<std::size_t>(dim); ++j) {
      const double x = static_cast<double>(m[k * static_cast<std::size_t>(dim) + j]);
      s += x * x;
    }
    out[k] = static_cast<float>(s);
  }
  return out;
}

std::vector<float> linear_of_rows(const std::vector<float>& rows_in, int rows, int in,
                                  const std::vector<float>& weight, const std::vector<float>& bias,
                                  int out) {
  const auto r = static_cast<std::size_t>(rows), ni = static_cast<std::size_t>(in),
             no = static_cast<std::size_t>(out);
  std::vector<float> table(r * no);
  for (std::size_t k = 0; k < r; ++k) {
    const float* x = rows_in.data() + k * ni;
    for (std::size_t c = 0; c < no; ++c) {
      const float* w = weight.data() + c * ni;
      double s = static_cast<double>(bias[c]);
      for (std::size_t j = 0; j < ni; ++j)
        s += static_cast<double>(w[j]) * static_cast<double>(x[j]);
      table[k * no + c] = static_cast<float>(s);
    }
  }
  return table;
}

}  // namespace occwm::convert
