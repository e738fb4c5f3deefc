// Helpers of the golden-vector parity tests: a block tracer that keeps copies, probes/stats the
// way occwm.golden records them, and the relative-error rule of docs/export-format.md.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "occwm/trace.h"
#include "test_safetensors.h"

namespace occwm::testing {

// A traced block output, unpadded channels-last (h, w, c).
struct Captured {
  int h = 0, w = 0, c = 0;
  std::vector<float> v;
  [[nodiscard]] double at(int x, int y, int ch) const {
    return static_cast<double>(v[(static_cast<size_t>(x) * w + y) * c + ch]);
  }
};

class Recorder : public BlockTrace {
 public:
  long tokenizer_frame = 0;  // the frame index to file tokenizer blocks under
  std::map<std::pair<std::string, long>, Captured> blocks;

  void on_block(const TraceTensor& t) noexcept override {
    try {
      Captured c{t.h, t.w, t.channels, {}};
      c.v.resize(static_cast<size_t>(t.h) * t.w * t.channels);
      for (int x = 0; x < t.h; ++x)
        for (int y = 0; y < t.w; ++y)
          for (int ch = 0; ch < t.channels; ++ch)
            c.v[(static_cast<size_t>(x) * t.w + y) * t.channels + ch] = t.value(x, y, ch);
      blocks[{t.name, t.world ? t.frame : tokenizer_frame}] = std::move(c);
    } catch (...) {
    }
  }
  [[nodiscard]] bool has(const std::string& name, long frame) const {
    return blocks.count({name, frame}) > 0;
  }
  [[nodiscard]] const Captured& get(const std::string& name, long frame) const {
    return blocks.at({name, frame});
  }
};

// (C, P) values at the probe cells.
inline std::vector<double> probe(const Captured& t, const std::vector<std::int32_t>& cells) {
  const size_t p = cells.size() / 2;
  std::vector<double> out(static_cast<size_t>(t.c) * p);
  for (int ch = 0; ch < t.c; ++ch)
    for (size_t i = 0; i < p; ++i) out[ch * p + i] = t.at(cells[2 * i], cells[2 * i + 1], ch);
  return out;
}

// (C, 2): per-channel mean and root-mean-square over the grid.
inline std::vector<double> stats(const Captured& t) {
  std::vector<double> out(static_cast<size_t>(t.c) * 2);
  const double n = static_cast<double>(t.h) * t.w;
  for (int ch = 0; ch < t.c; ++ch) {
    double s = 0.0, q = 0.0;
    for (int x = 0; x < t.h; ++x)
      for (int y = 0; y < t.w; ++y) {
        const double v = t.at(x, y, ch);
        s += v;
        q += v * v;
      }
    out[2 * ch] = s / n;
    out[2 * ch + 1] = std::sqrt(q / n);
  }
  return out;
}

// max |got - ref| / max |ref| (docs/export-format.md "How to compare").
inline double relative_error(const std::vector<double>& got, const std::vector<double>& ref) {
  double err = 0.0, scale = 1e-12;
  for (size_t i = 0; i < ref.size() && i < got.size(); ++i) {
    err = std::max(err, std::abs(got[i] - ref[i]));
    scale = std::max(scale, std::abs(ref[i]));
  }
  if (got.size() != ref.size()) return std::numeric_limits<double>::infinity();
  return err / scale;
}

inline void append(std::vector<double>& a, const std::vector<double>& b) {
  a.insert(a.end(), b.begin(), b.end());
}

}  // namespace occwm::testing
