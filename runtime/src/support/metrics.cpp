#include "occwm/metrics.h"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace occwm {

Confusion::Confusion(int n) : classes(n) {
  if (n < 2 || n > kMaxClasses) {
    throw std::invalid_argument("metrics: " + std::to_string(n) + " classes, expected 2.." +
                                std::to_string(kMaxClasses));
  }
}

void Confusion::add(std::span<const std::uint8_t> gt, std::span<const std::uint8_t> pred,
                    std::span<const std::uint8_t> mask) {
  if (gt.size() != pred.size()) {
    throw std::invalid_argument("metrics: ground truth has " + std::to_string(gt.size()) +
                                " voxels, prediction " + std::to_string(pred.size()));
  }
  if (!mask.empty() && mask.size() != gt.size()) {
    throw std::invalid_argument("metrics: mask has " + std::to_string(mask.size()) +
                                " voxels, ground truth " + std::to_string(gt.size()));
  }
  std::array<std::uint64_t, kMaxClasses * kMaxClasses> local{};
  const int n = classes;
  for (std::size_t i = 0; i < gt.size(); ++i) {
    const std::uint8_t g = gt[i];
    std::uint8_t p = pred[i];
    if (!is_valid_label(g, n) || !is_valid_label(p, n)) {
      throw std::invalid_argument("metrics: label " + std::to_string(is_valid_label(g, n) ? p : g) +
                                  " at voxel " + std::to_string(i) + " is not a class (0.." +
                                  std::to_string(n - 1) + ") or unknown (255)");
    }
    if (g == kUnknown || (!mask.empty() && mask[i] == 0)) continue;
    if (p == kUnknown) p = kEmpty;
    ++local[static_cast<std::size_t>(g) * kMaxClasses + p];
  }
  for (std::size_t i = 0; i < counts.size(); ++i) counts[i] += local[i];
}

void Confusion::merge(const Confusion& other) {
  if (other.classes != classes) {
    if (other.total() == 0) return;
    if (total() != 0) {
      throw std::invalid_argument("metrics: merging counts of " + std::to_string(other.classes) +
                                  " classes into counts of " + std::to_string(classes));
    }
    classes = other.classes;
  }
  for (std::size_t i = 0; i < counts.size(); ++i) counts[i] += other.counts[i];
}

std::uint64_t Confusion::total() const {
  std::uint64_t t = 0;
  for (auto c : counts) t += c;
  return t;
}

Scores score(const Confusion& c) {
  auto at = [&](int g, int p) { return c.counts[static_cast<std::size_t>(g * kMaxClasses + p)]; };
  const int classes = c.classes;
  Scores s;
  s.classes = classes;
  s.per_class.fill(std::numeric_limits<double>::quiet_NaN());
  s.voxels = c.total();
  // Geometric IoU: occupied = any class 1..classes-1.
  std::uint64_t tp = 0, fp = 0, fn = 0;
  for (int g = 0; g < classes; ++g) {
    for (int p = 0; p < classes; ++p) {
      const bool go = g != kEmpty, po = p != kEmpty;
      if (go && po) tp += at(g, p);
      if (!go && po) fp += at(g, p);
      if (go && !po) fn += at(g, p);
    }
  }
  const std::uint64_t geo = tp + fp + fn;
  s.iou = geo == 0 ? std::numeric_limits<double>::quiet_NaN()
                   : static_cast<double>(tp) / static_cast<double>(geo);
  double sum = 0.0;
  int n = 0;
  for (int cls = 1; cls < classes; ++cls) {
    const std::uint64_t ctp = at(cls, cls);
    std::uint64_t cfp = 0, cfn = 0;
    for (int o = 0; o < classes; ++o) {
      if (o == cls) continue;
      cfp += at(o, cls);
      cfn += at(cls, o);
    }
    const std::uint64_t den = ctp + cfp + cfn;
    const auto idx = static_cast<std::size_t>(cls - 1);
    s.present[idx] = den > 0;
    if (den > 0) {
      s.per_class[idx] = static_cast<double>(ctp) / static_cast<double>(den);
      sum += s.per_class[idx];
      ++n;
    } else {
      s.per_class[idx] = std::numeric_limits<double>::quiet_NaN();
    }
  }
  s.miou = n == 0 ? std::numeric_limits<double>::quiet_NaN() : sum / n;
  return s;
}

}  // namespace occwm
