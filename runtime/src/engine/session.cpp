#include "occwm/session.h"

#include <utility>

#include "engine/session_state.h"
#include "kernels/isa.h"

namespace occwm {

Session::Session(std::shared_ptr<const Model> model, const SessionParams& params)
    : s_(std::make_unique<engine::SessionState>(std::move(model), params, std::span<std::byte>{})) {
}

Session::Session(std::shared_ptr<const Model> model, const SessionParams& params,
                 std::span<std::byte> arena)
    : s_(std::make_unique<engine::SessionState>(std::move(model), params, arena)) {
  if (arena.empty()) throw std::invalid_argument("Session: empty arena");
}

std::size_t Session::arena_bytes(const Model& model, const SessionParams& params) {
  return engine::arena_breakdown(model, params).total;
}

Session::Session(Session&&) noexcept = default;
Session& Session::operator=(Session&&) noexcept = default;
Session::~Session() = default;

Status Session::observe(std::span<const std::uint8_t> labels, const FramePose& pose) noexcept {
  return s_->observe(labels, pose);
}

Status Session::observe_tokens(std::span<const std::int32_t> tokens,
                               const FramePose& pose) noexcept {
  return s_->observe_tokens(tokens, pose);
}

Status Session::observe_forecast(std::span<const std::int32_t> tokens,
                                 std::span<const std::uint8_t> labels,
                                 const FramePose& pose) noexcept {
  return s_->observe_forecast(tokens, labels, pose);
}

Status Session::predict(const FramePose& next_pose, const ForecastBuffers& out) noexcept {
  return s_->rollout(std::span<const FramePose>(&next_pose, 1), out);
}

Status Session::rollout(std::span<const FramePose> future_poses,
                        const ForecastBuffers& out) noexcept {
  return s_->rollout(future_poses, out);
}

Status Session::encode(std::span<const std::uint8_t> labels,
                       std::span<std::int32_t> tokens) noexcept {
  return s_->encode(labels, tokens);
}

Status Session::decode(std::span<const std::int32_t> tokens, std::span<std::uint8_t> labels,
                       std::span<float> class_probs, std::span<float> class_logits) noexcept {
  return s_->decode(tokens, labels, class_probs, class_logits);
}

void Session::reset() noexcept { s_->reset(); }
int Session::frames_observed() const noexcept { return s_->frames_observed(); }
int Session::world_steps() const noexcept { return s_->world_steps(); }
ObserveOutcome Session::last_observe() const noexcept { return s_->last_observe(); }
FaultCounters Session::faults() const noexcept { return s_->faults(); }

const char* observe_outcome_name(ObserveOutcome outcome) noexcept {
  switch (outcome) {
    case ObserveOutcome::kNone:
      return "none";
    case ObserveOutcome::kObserved:
      return "observed";
    case ObserveOutcome::kResetByPoseJump:
      return "reset-by-pose-jump";
    case ObserveOutcome::kSkippedUnknown:
      return "skipped-unknown-frame";
  }
  return "?";
}
std::span<const std::int32_t> Session::last_tokens() const noexcept { return s_->last_tokens(); }
std::size_t Session::arena_size() const noexcept { return s_->arena_size(); }
const SessionParams& Session::params() const noexcept { return s_->params(); }
bool Session::runs_world_model() const noexcept { return s_->runs_world_model(); }
KernelIsa Session::isa() const noexcept { return s_->isa(); }
Precision Session::precision() const noexcept { return s_->precision(); }

const char* precision_name(Precision precision) noexcept {
  switch (precision) {
    case Precision::kAuto:
      return "auto";
    case Precision::kFp32:
      return "fp32";
    case Precision::kBf16:
      return "bf16";
  }
  return "?";
}
const Model& Session::model() const noexcept { return s_->model(); }
void Session::set_trace(BlockTrace* trace) noexcept { s_->set_trace(trace); }

// The kernels' ISA names (kernels/isa.cpp): string literals, so data() is NUL-terminated.
const char* kernel_isa_name(KernelIsa isa) noexcept { return kernels::isa_name(isa).data(); }

}  // namespace occwm
