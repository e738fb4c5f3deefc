// A Session runs one robot's stream through a Model: it owns the temporal state (the world
// model's causal-conv rings and attention K/V caches) and every activation buffer, all planned
// in one arena when the session is created.
//
// State machine (docs/runtime.md "Sessions"). Frame t's world step needs frame t's tokens and
// the pose condition t -> t+1, so it can only run once the pose of t+1 is known:
//
//   empty   --observe(L0, P0)-->  pending frame 0 (tokenised; no world step yet)
//   pending t --observe(L_t+1, P_t+1)--> commits the world step of frame t with the condition
//              P_t -> P_t+1, then tokenises frame t+1: pending frame t+1
//   pending t --predict(P)-->     a speculative world step of frame t with P_t -> P, decoded:
//              the forecast of frame t+1 at pose P. The committed history is not changed.
//   pending t --rollout(P1..Pk)--> k speculative steps: frame t with P_t -> P1, then each
//              forecast's argmax tokens fed back with P_i -> P_i+1; k forecasts. The committed
//              history is not changed: observe may follow as if the rollout never happened.
//   any --reset()--> empty
//
// A predict followed by an observe whose pose gives bit-identical conditions (or any pose with a
// pose-free variant) reuses the speculative step instead of recomputing it.
//
// History: a world step sees its own frame and, through the per-layer state, earlier frames:
// each causal conv keeps its last k_t - 1 inputs, each attention the K/V of its last W - 1
// frames (W = attn_window = 16). Streaming is therefore exactly the reference `forward_full`
// over the whole stream with its W-frame attention mask, at one frame of work per step; older
// frames are dropped from the state as they leave every window.
//
// Step calls (observe, observe_tokens, predict, rollout, encode, decode, reset) are noexcept,
// allocate nothing and report bad input through Status, leaving the session unchanged.
// A Session is not thread-safe; use one per thread (they may share the Model).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "occwm/model.h"
#include "occwm/session_params.h"
#include "occwm/status.h"
#include "occwm/trace.h"

namespace occwm {

namespace engine {
class SessionState;
}

// Caller-provided outputs of predict (one frame) / rollout (k frames, frame-major). Every span
// is optional; an empty span is not written. Without labels and class_probs nothing is decoded
// (tokens-only forecasting skips the tokenizer decoder).
struct ForecastBuffers {
  std::span<std::uint8_t> labels;  // voxel_count per frame, classes 0..11 (never 255)
  std::span<float> class_probs;    // voxel_count * num_classes per frame, [voxel][class]
  std::span<std::int32_t> tokens;  // token_count per frame: argmax codes
  std::span<float> token_logits;   // token_count * codebook_size per frame, [cell][code]
};

class Session {
 public:
  static constexpr std::size_t kArenaAlignment = 64;

  // Throws std::invalid_argument (bad params, unsupported ISA) or std::bad_alloc.
  explicit Session(std::shared_ptr<const Model> model, const SessionParams& params = {});
  // Uses the caller's arena (at least arena_bytes(), kArenaAlignment-aligned) for every buffer;
  // it must outlive the session. Throws std::invalid_argument when it is too small/misaligned.
  Session(std::shared_ptr<const Model> model, const SessionParams& params,
          std::span<std::byte> arena);
  // The arena a session with these params needs, in bytes.
  static std::size_t arena_bytes(const Model& model, const SessionParams& params);

  // A moved-from Session may only be destroyed or assigned to.
  Session(Session&&) noexcept;
  Session& operator=(Session&&) noexcept;
  ~Session();

  // Tokenises one observed frame (labels (x * 60 + y) * 36 + z, 0..11 or 255) and appends it
  // to the history; runs the world step of the previous frame (see above).
  Status observe(std::span<const std::uint8_t> labels, const FramePose& pose) noexcept;
  // The same with the frame already tokenised (token_count codes, flat x * 30 + y).
  Status observe_tokens(std::span<const std::int32_t> tokens, const FramePose& pose) noexcept;
  // A forecast fed back as the next frame, as a rollout does: its tokens (the world model's
  // argmax codes) drive the world model, its labels (0..11) are what a geometry head
  // (roboocc-geo) warps next. A head with a history of observed frames (format 1.2, no rollout
  // feedback) keeps that history as it is: its rollouts fuse observations only. For models
  // without a geometry head this is observe_tokens. An aligned model (roboocc-aligned, no
  // tokenizer) takes no tokens (an empty span) and likewise keeps its history of observed
  // frames: the forecast only advances its world model to `pose`. A session without the world
  // model (a warp-only geometry head's default) takes no tokens either.
  Status observe_forecast(std::span<const std::int32_t> tokens,
                          std::span<const std::uint8_t> labels, const FramePose& pose) noexcept;
  // Forecast of the next frame at `next_pose` (speculative).
  Status predict(const FramePose& next_pose, const ForecastBuffers& out) noexcept;
  // Autoregressive forecasts at future_poses[0..k) (speculative).
  Status rollout(std::span<const FramePose> future_poses, const ForecastBuffers& out) noexcept;
  // Stateless tokenizer use: labels -> tokens, and tokens -> labels / probabilities / raw class
  // logits ([voxel][class]).
  Status encode(std::span<const std::uint8_t> labels, std::span<std::int32_t> tokens) noexcept;
  Status decode(std::span<const std::int32_t> tokens, std::span<std::uint8_t> labels,
                std::span<float> class_probs = {}, std::span<float> class_logits = {}) noexcept;
  // Forgets the history (the next observe starts a new stream).
  void reset() noexcept;

  // Snapshots (snapshot.h): the committed streaming state as a .occsnap file, and back. Not
  // step calls: they allocate, and throw. save_snapshot(path) writes atomically (temporary file
  // + rename; IoError). restore_snapshot throws FormatError naming the problem (another model,
  // another world-model setting, a damaged file, ...) and then leaves the session unchanged; on
  // success the session is where the saved one was (its speculative state dropped).
  [[nodiscard]] std::vector<std::uint8_t> save_snapshot() const;
  void save_snapshot(const std::filesystem::path& path) const;
  void restore_snapshot(std::span<const std::uint8_t> bytes);
  void restore_snapshot(const std::filesystem::path& path);

  [[nodiscard]] int frames_observed() const noexcept;  // since creation / reset
  // What the latest observe / observe_tokens did (a refused call leaves it as it was), and the
  // faults met so far (SessionParams' policies).
  [[nodiscard]] ObserveOutcome last_observe() const noexcept;
  [[nodiscard]] FaultCounters faults() const noexcept;
  [[nodiscard]] int world_steps() const noexcept;  // committed world steps
  // Tokens of the latest observed frame (empty before the first observe, and always in a session
  // without the world model, which does not tokenise what it observes).
  [[nodiscard]] std::span<const std::int32_t> last_tokens() const noexcept;
  [[nodiscard]] std::size_t arena_size() const noexcept;
  // The params as given (world_model unset = the model decides); runs_world_model() is what
  // was decided.
  [[nodiscard]] const SessionParams& params() const noexcept;
  [[nodiscard]] bool runs_world_model() const noexcept;
  [[nodiscard]] KernelIsa isa() const noexcept;        // the one in use (never kAuto)
  [[nodiscard]] Precision precision() const noexcept;  // the one in use (never kAuto)
  [[nodiscard]] const Model& model() const noexcept;
  // Per-block callback (trace.h); nullptr turns it off.
  void set_trace(BlockTrace* trace) noexcept;

 private:
  std::unique_ptr<engine::SessionState> s_;
};

const char* kernel_isa_name(KernelIsa isa) noexcept;
const char* observe_outcome_name(ObserveOutcome outcome) noexcept;  // "observed", ...
const char* precision_name(Precision precision) noexcept;           // "auto", "fp32", "bf16"

}  // namespace occwm
