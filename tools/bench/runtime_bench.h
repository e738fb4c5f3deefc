// The runtime's side of `occwm bench`: per-operation latency of a Session on a real sequence.
//
// Operations, at steady state (the history holds a full attention window of observed frames):
//   observe       one observed frame right after a predict at its pose (the robot loop): the
//                 tokenizer encoder plus committing the already computed world step
//   encode        the tokenizer encoder alone on one frame (Session::encode): the other engines'
//                 observe; a session without the world model runs none of it in its observe
//   predict       the forecast of the next frame at a new pose: one world step + decoding
//   step          observe + predict, one iteration of a fixed-rate robot loop
//   rollout_step  a 1-step rollout
//   rollout6      a 6-step rollout (the paper's autoregressive task), every forecast decoded
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "occwm/model.h"
#include "occwm/sequence.h"
#include "occwm/session.h"
#include "timing.h"

namespace occwm::bench {

struct RuntimeBenchOptions {
  int threads = 1;
  Precision precision = Precision::kFp32;
  // SessionParams::world_model (unset: what the model needs, as its users' default sessions).
  std::optional<bool> world_model = std::nullopt;
  int warmup = 3;
  int reps = 20;
};

struct RuntimeBenchResult {
  int threads = 1;
  std::string isa;
  std::string precision;    // "fp32" | "bf16"
  bool world_model = true;  // the session ran it (Session::runs_world_model)
  std::size_t arena_bytes = 0;
  std::map<std::string, TimingStats> ops;  // observe, encode, predict, step, rollout_step, rollout6
};

// Throws std::runtime_error when the sequence is too short or a step fails.
RuntimeBenchResult run_runtime_bench(const std::shared_ptr<const Model>& model, const Sequence& seq,
                                     const RuntimeBenchOptions& opts);

// The runtime's forecast at the bench's check point, for comparing with the reference: a fresh
// session observes frames 0..W-1 (W = the history window) and predicts frame W at its pose.
struct RuntimeForecast {
  std::vector<std::uint8_t> labels;  // voxel_count
  std::vector<std::int32_t> tokens;  // token_count: the world model's argmax codes
};
RuntimeForecast runtime_check_forecast(const std::shared_ptr<const Model>& model,
                                       const Sequence& seq, Precision precision = Precision::kFp32);

// Model::load repeated `reps` times (the file is in the page cache after the first).
TimingStats time_model_load(const std::filesystem::path& path, int reps);

nlohmann::json to_json(const RuntimeBenchResult& r);

}  // namespace occwm::bench
