// An out-of-tree C++ embedder of the installed occwm package: loads a model, observes the first
// frames of a sequence and forecasts the next one through the C++ API, then prints one line.
//   occwm_consumer_cpp MODEL.occwm SEQUENCE.occseq
// Built by tests/install/run_install_test.sh against an installed prefix only (find_package and
// pkg-config), with no Eigen on the include path.
#include <cstdint>
#include <cstdio>
#include <exception>
#include <vector>

#include "occwm/model.h"
#include "occwm/sequence.h"
#include "occwm/session.h"

namespace {

occwm::FramePose pose_of(const occwm::Frame& f) {
  occwm::FramePose p;
  for (std::size_t i = 0; i < 16; ++i) {
    p.cam_to_world[i] = static_cast<double>(f.cam_to_world[i]);
    p.grid_to_world[i] = static_cast<double>(f.grid_to_world[i]);
  }
  return p;
}

int run(const char* model_path, const char* sequence_path) {
  const auto model = occwm::Model::load(model_path);
  const occwm::Sequence seq = occwm::read_sequence(sequence_path);
  if (seq.frames.size() < 3) {
    std::fprintf(stderr, "%s: needs at least 3 frames\n", sequence_path);
    return 1;
  }
  occwm::Session session(model);
  for (std::size_t t = 0; t + 1 < 3; ++t) {
    const occwm::Status s = session.observe(seq.frames[t].labels, pose_of(seq.frames[t]));
    if (!s) {
      std::fprintf(stderr, "observe: %s\n", s.message());
      return 1;
    }
  }
  const occwm::Frame& target = seq.frames[2];
  std::vector<std::uint8_t> forecast(target.labels.size());
  occwm::ForecastBuffers out;
  out.labels = forecast;
  const occwm::Status s = session.predict(pose_of(target), out);
  if (!s) {
    std::fprintf(stderr, "predict: %s\n", s.message());
    return 1;
  }
  std::size_t known = 0, right = 0;
  for (std::size_t v = 0; v < forecast.size(); ++v) {
    if (target.labels[v] == 255) continue;
    ++known;
    right += forecast[v] == target.labels[v] ? 1 : 0;
  }
  std::printf("consumer: forecast %zu voxels, %.1f%% of the known ones right\n", forecast.size(),
              known == 0 ? 0.0 : 100.0 * static_cast<double>(right) / static_cast<double>(known));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s MODEL.occwm SEQUENCE.occseq\n", argv[0]);
    return 2;
  }
  try {
    return run(argv[1], argv[2]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
