#pragma once
// The exact rewrites done once at conversion time, in double precision rounded to float.
#include <string>
#include <vector>

namespace occwm::convert {

// PyTorch's BatchNorm3d default; the reference never changes it (docs/export-format.md).
inline constexpr double kBatchNormEps = 1e-5;

struct ChannelAffineValues {
  std::vector<float> scale, shift;
};

// Eval-mode BatchNorm as y = scale * x + shift: scale = weight / sqrt(running_var + eps),
// shift = bias - running_mean * scale. Throws FormatError (naming `what`) on a variance that is
// not positive or a result that is not finite.
ChannelAffineValues batch_norm_affine(const std::vector<float>& weight,
                                      const std::vector<float>& bias,
                                      const std::vector<float>& mean, const std::vector<float>& var,
                                      double eps, const std::string& what);

// |row_k|^2 of a (rows, dim) matrix.
std::vector<float> squared_row_norms(const std::vector<float>& m, int rows, int dim);

// Row k = W codebook[k] + b: a (rows, out) table of a linear (out, in) applied to every row.
std::vector<float> linear_of_rows(const std::vector<float>& rows_in, int rows, int in,
                                  const std::vector<float>& weight, const std::vector<float>& bias,
                                  int out);

}  // namespace occwm::convert
