// Shared fixtures of the session tests: the golden small model, a synthetic stream of frames
// and poses, and a logits recorder.
#pragma once

#include <cmath>
#include <cstdint>
#include <map>
#include <memory>
#include <vector>

#include "occwm/model_graph.h"
#include "occwm/session.h"
#include "test_golden_model.h"
#include "test_safetensors.h"

namespace occwm::testing {

inline std::shared_ptr<const Model> small_model(const std::string& variant = "roboocc",
                                                int window = 0) {
  return Model::from_graph(golden_graph("small", variant, window).graph);
}

// A camera/grid trajectory that yaws 3 degrees and moves 0.1 m per frame (rigid, double).
inline FramePose stream_pose(int t) {
  const double yaw = 0.052359877559829887 * t;
  const double c = std::cos(yaw), s = std::sin(yaw);
  FramePose p;
  p.grid_to_world = {c, -s, 0, 0.1 * t, s, c, 0, 0.03 * t, 0, 0, 1, 0, 0, 0, 0, 1};
  // camera looking along the grid's +x (OpenCV axes), 1.2 m up
  const double r[9] = {0, 0, 1, -1, 0, 0, 0, -1, 0};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      double v = 0.0;
      for (int k = 0; k < 3; ++k) v += p.grid_to_world[i * 4 + k] * r[k * 3 + j];
      p.cam_to_world[i * 4 + j] = v;
    }
  }
  p.cam_to_world[3] = 0.1 * t;
  p.cam_to_world[7] = 0.03 * t + 0.5;
  p.cam_to_world[11] = 1.2;
  return p;
}

// The golden input frames (4), cycled, as labels.
inline std::vector<std::uint8_t> stream_labels(int t) {
  static const std::vector<double> all =
      read_safetensors(golden_dir() / "inputs.safetensors").at("labels").values();
  const int v = 60 * 60 * 36;
  std::vector<std::uint8_t> out(v);
  const int f = t % 4;
  for (int i = 0; i < v; ++i)
    out[i] = static_cast<std::uint8_t>(all[static_cast<size_t>(f) * v + i]);
  return out;
}

// Deterministic pseudo-random tokens.
inline std::vector<std::int32_t> stream_tokens(int t, int cells = 900, int codes = 512) {
  std::vector<std::int32_t> out(cells);
  std::uint64_t h = 0x9e3779b97f4a7c15ull * static_cast<std::uint64_t>(t + 1);
  for (int i = 0; i < cells; ++i) {
    h ^= h >> 33;
    h *= 0xff51afd7ed558ccdull;
    h ^= h >> 29;
    out[i] = static_cast<std::int32_t>(h % static_cast<std::uint64_t>(codes));
  }
  return out;
}

// Keeps the logits of every world step (by frame index).
class LogitsRecorder : public BlockTrace {
 public:
  std::map<long, std::vector<float>> logits;
  void on_block(const TraceTensor& t) noexcept override {
    if (!t.world || std::string_view(t.name) != "logits") return;
    try {
      auto& v = logits[t.frame];
      v.assign(t.data, t.data + static_cast<size_t>(t.h) * t.w * t.channels);
    } catch (...) {
    }
  }
};

// Everything a forecast can return, sized for k frames.
struct Forecast {
  std::vector<std::uint8_t> labels;
  std::vector<float> probs, logits;
  std::vector<std::int32_t> tokens;
  Forecast(const Model& m, int k, bool all = true)
      : labels(static_cast<size_t>(k) * m.voxel_count()),
        probs(all ? static_cast<size_t>(k) * m.voxel_count() * m.num_classes() : 0),
        logits(all ? static_cast<size_t>(k) * m.token_count() * m.codebook_size() : 0),
        tokens(static_cast<size_t>(k) * m.token_count()) {}
  ForecastBuffers buffers() { return {labels, probs, tokens, logits}; }
  bool operator==(const Forecast& o) const {
    return labels == o.labels && probs == o.probs && logits == o.logits && tokens == o.tokens;
  }
};

}  // namespace occwm::testing
