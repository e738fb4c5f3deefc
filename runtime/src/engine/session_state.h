// The implementation behind occwm::Session (session.h documents the behaviour).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>

#include "engine/state.h"
#include "kernels/thread_pool.h"
#include "kernels/types.h"
#include "occwm/session.h"

namespace occwm::engine {

// Where a session's arena goes (bytes), for the docs and benchmarks.
struct ArenaBreakdown {
  std::size_t state = 0;    // committed temporal state (conv rings + K/V caches)
  std::size_t rollout = 0;  // speculative (rollout) state
  std::size_t scratch = 0;  // activations: max of encoder, decoder, world step
  std::size_t encoder = 0, decoder = 0, world = 0;
  std::size_t total = 0;
};
ArenaBreakdown arena_breakdown(const Model& model, const SessionParams& params);

// A session's committed streaming state (what a snapshot holds; format/snapshot/file.cpp):
// views into the session, or into a decoded snapshot on restore.
struct CommittedState {
  std::span<const std::byte> arena;              // the arena's committed region
  std::span<const std::int32_t> pending_tokens;  // empty unless the world model tokenises
  int frames = 0;
  long committed = 0;
  FramePose pending_pose;
  int hist_count = 0, hist_newest = 0;
};

// Numbers the layout of the committed region (plan.cpp): bump it when that layout changes, so
// that snapshots of the old layout are refused instead of misread.
inline constexpr std::uint32_t kCommittedStateLayout = 1;

// The ISA a session with these params uses (throws std::invalid_argument when unavailable).
kernels::Isa resolve_isa(KernelIsa requested);

class SessionState {
 public:
  SessionState(std::shared_ptr<const Model> model, const SessionParams& params,
               std::span<std::byte> arena);
  ~SessionState();
  SessionState(const SessionState&) = delete;
  SessionState& operator=(const SessionState&) = delete;

  Status observe(std::span<const std::uint8_t> labels, const FramePose& pose) noexcept;
  Status observe_tokens(std::span<const std::int32_t> tokens, const FramePose& pose) noexcept;
  Status observe_forecast(std::span<const std::int32_t> tokens,
                          std::span<const std::uint8_t> labels, const FramePose& pose) noexcept;
  Status rollout(std::span<const FramePose> poses, const ForecastBuffers& out) noexcept;
  Status encode(std::span<const std::uint8_t> labels, std::span<std::int32_t> tokens) noexcept;
  Status decode(std::span<const std::int32_t> tokens, std::span<std::uint8_t> labels,
                std::span<float> probs, std::span<float> logits) noexcept;
  void reset() noexcept;

  int frames_observed() const noexcept { return frames_; }
  int world_steps() const noexcept { return static_cast<int>(committed_); }
  ObserveOutcome last_observe() const noexcept { return last_observe_; }
  FaultCounters faults() const noexcept { return faults_; }
  bool runs_world_model() const noexcept { return world_; }
  std::span<const std::int32_t> last_tokens() const noexcept;
  std::size_t arena_size() const noexcept { return arena_size_; }
  const SessionParams& params() const noexcept { return params_; }
  KernelIsa isa() const noexcept;
  Precision precision() const noexcept;
  const Model& model() const noexcept { return *model_; }
  void set_trace(BlockTrace* trace) noexcept { trace_ = trace; }

  // The committed state, valid until the next call that changes the session.
  CommittedState committed_state() const noexcept;
  // Checks `c` against this session (region size, counters, history labels and poses, tokens,
  // finite floats) and, when it fits, makes it the committed state (the speculative state is
  // dropped). A refused state changes nothing.
  Status restore_committed(const CommittedState& c) noexcept;

 private:
  Status check_labels(std::span<const std::uint8_t> labels) const noexcept;
  // The perception-fault policies for an observed frame at `pose` (labels: empty for tokens):
  // ok and *proceed = false for a skipped frame; an error for a refused pose jump; otherwise
  // ok, after a reset when the pose jumped.
  Status admit(std::span<const std::uint8_t> labels, const FramePose& pose, const char* what,
               bool* proceed) noexcept;
  // Observes checked tokens (observe_tokens after the fault policies, observe_forecast without).
  void append_tokens(std::span<const std::int32_t> tokens, const FramePose& pose) noexcept;
  Status check_tokens(std::span<const std::int32_t> tokens, const char* what) const noexcept;
  Status check_forecast(const ForecastBuffers& out, std::size_t frames) const noexcept;
  // The world step of the pending frame with the condition pending pose -> next (observe).
  void commit_pending(const FramePose& next) noexcept;
  // The aligned model's inputs for a forecast at `to` (the observed history warped into its
  // grid: Buffers::aligned features, prior, class mass), then, when the session runs the world
  // model, the world step of frame f with the condition `cond` (its decoded cells).
  void aligned_step(const FramePose& to, const float* cond, long f) noexcept;
  // The aligned model's voxel finish of the last aligned_step into the optional outputs.
  void aligned_finish(std::uint8_t* labels, float* probs) noexcept;
  int history_len() const noexcept;
  void append(const FramePose& pose) noexcept;
  // Each of these is one stage, run by the session's thread pool.
  void world_step(const std::int32_t* tokens, const float* cond, long f,
                  std::int32_t* out_tokens) noexcept;
  void encode_into(const std::uint8_t* labels, std::int32_t* tokens) noexcept;
  void decode_into(const std::int32_t* tokens, std::uint8_t* labels, float* probs,
                   float* logits) noexcept;
  // The next slot of the geometry head's history (its pose recorded); the caller fills it.
  std::uint8_t* history_push(const FramePose& pose) noexcept;
  // The geometry head's forecast of rollout step `step` at poses[step] (from the observed
  // history, or a feedback rollout's previous forecast), into geo_prev and the optional outputs.
  void geo_forecast(std::size_t step, std::span<const FramePose> poses, std::uint8_t* labels,
                    float* probs) noexcept;

  struct ArenaDelete {
    std::size_t size;
    void operator()(std::byte* p) const noexcept;
  };

  std::shared_ptr<const Model> model_;
  const Prepared* p_;
  SessionParams params_;
  kernels::Exec exec_;
  std::unique_ptr<std::byte[], ArenaDelete> owned_;
  std::byte* arena_ = nullptr;
  std::size_t arena_size_ = 0;
  Buffers b_;
  std::unique_ptr<kernels::ThreadPool> pool_;
  int cells_ = 0, voxels_ = 0;

  // State machine (session.h): frames_ observed since reset; the world steps of frames
  // 0 .. committed_-1 are committed; frame committed_ is the pending one (when frames_ > 0).
  int frames_ = 0;
  long committed_ = 0;
  FramePose pending_pose_;
  // The head slot holds a speculative step of the pending frame with this condition.
  bool head_valid_ = false;
  bool world_ = false;  // the session runs the world model (SessionParams::world_model)
  float head_cond_[18] = {};
  FramePose head_pose_;  // an aligned model's speculative step: the pose it forecast
  // The history ring of the geometry head or the aligned model (Buffers::hist_labels):
  // hist_count_ frames held, the newest in
  // slot hist_newest_.
  static constexpr int kMaxHistory = GeoHeadGraph::kMaxHistory;
  int hist_count_ = 0, hist_newest_ = 0;
  BlockTrace* trace_ = nullptr;
  ObserveOutcome last_observe_ = ObserveOutcome::kNone;
  FaultCounters faults_;
};

}  // namespace occwm::engine
