#include "scene.h"

#include <spdlog/spdlog.h>

#include <unistd.h>

#include <system_error>

#include "occwm/synth/generator.h"

namespace occwm::bench {

namespace fs = std::filesystem;

namespace {
std::string pid_suffix() { return std::to_string(static_cast<long>(::getpid())); }
}  // namespace

BenchScene::~BenchScene() {
  std::error_code ec;
  if (!temp.empty()) fs::remove(temp, ec);
}

void load_scene(const BenchPlan& plan, bool need_file, BenchScene& s) {
  if (!plan.sequence.empty()) {
    s.seq = read_sequence(plan.sequence);
    s.path = plan.sequence.string();
    s.described = plan.sequence.string();
    return;
  }
  synth::SynthOptions o;
  o.frames = kGeneratedFrames;
  s.seq = synth::generate_scene(1, "bench_scene", "bench", o);
  s.described = "generated in memory: synthetic scene, seed 1, " +
                std::to_string(kGeneratedFrames) + " frames";
  spdlog::info("bench: no --sequence; {}", s.described);
  if (need_file) {
    s.temp = fs::temp_directory_path() / ("occwm-bench-" + pid_suffix() + ".occseq");
    write_sequence(s.temp, s.seq);
    s.path = s.temp.string();
  }
}

WorkDir::WorkDir() : path(fs::temp_directory_path() / ("occwm-bench-" + pid_suffix())) {
  fs::create_directories(path);
}

WorkDir::~WorkDir() {
  std::error_code ec;
  fs::remove_all(path, ec);
}

}  // namespace occwm::bench
