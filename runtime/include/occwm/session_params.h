// What a session is created with and fed: the pose of a frame (FramePose) and the session's
// parameters (SessionParams, with the policies and counters of perception faults). Its own
// header so that code which configures or passes poses (the engine, tools, bindings) need not
// include the Session class (session.h).
#pragma once

#include <array>
#include <optional>

namespace occwm {

// The pose of one frame: row-major 4x4 rigid transforms (the .occseq frame poses).
struct FramePose {
  std::array<double, 16> cam_to_world{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  std::array<double, 16> grid_to_world{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
};

enum class KernelIsa : int { kAuto = 0, kPortable = 1, kAvx2 = 2, kAvx512 = 3 };

// The operands of the convs and linears. kBf16: weights and activations rounded to bfloat16,
// products summed in fp32 (AVX512_BF16 with the avx512 kernels; elsewhere a portable kernel of
// the same numerics, much slower than fp32); norms, attention, softmax, the codebook lookup
// and the geometry head's warp stay fp32. Forecasts differ slightly from fp32 (docs/runtime.md,
// "bf16").
enum class Precision : int { kAuto = 0, kFp32 = 1, kBf16 = 2 };

// What observe does with a frame whose camera moved more than SessionParams' limits from the
// previous observed frame (a relocalisation jump, a teleport, or frames missed across a fast
// turn): the world model and the history vote were made for one frame's motion.
enum class PoseJumpPolicy : int {
  kReset = 0,   // forget the history and start a new stream with this frame (reported)
  kRefuse = 1,  // refuse the observe (kFailedPrecondition); the session is unchanged
  kIgnore = 2,  // no check: fuse it as any other frame
};

// What observe does with a frame in which every voxel is unknown (a perception dropout).
enum class UnknownFramePolicy : int {
  kSkip = 0,     // not observed, as a missed frame: the session is unchanged (reported)
  kObserve = 1,  // observed as any other frame (its history slot holds no knowledge)
};

// The outcome of the latest observe / observe_tokens (Session::last_observe()).
enum class ObserveOutcome : int {
  kNone = 0,             // nothing observed since creation / reset
  kObserved = 1,         // the frame joined the history
  kResetByPoseJump = 2,  // the pose jumped: the history was forgotten, the frame starts anew
  kSkippedUnknown = 3,   // an all-unknown frame, not observed
};

// Faults met since the session was created (reset() does not clear them).
struct FaultCounters {
  int pose_jump_resets = 0;
  int pose_jumps_refused = 0;
  int unknown_frames_skipped = 0;
};

struct SessionParams {
  int threads = 1;  // OpenMP threads of every kernel (results do not depend on it)
  // The longest rollout the session plans scratch state for (predict counts as 1); 0 means any
  // length, at the cost of one more copy of the temporal state.
  int max_rollout = 0;
  // kAuto: the best the CPU supports, unless the environment variable OCCWM_ISA (portable,
  // avx2, avx512) says otherwise. An explicit choice the CPU lacks is refused at creation.
  KernelIsa isa = KernelIsa::kAuto;
  // kAuto: fp32, unless the environment variable OCCWM_PRECISION (fp32, bf16) says otherwise.
  Precision precision = Precision::kAuto;
  // Whether the session runs the world model. Unset (the default): what the model's forecast
  // needs (Model::world_model_by_default(): off for a geometry head that forecasts from the
  // warp of the observed frames alone, as roboocc-geo-small; on for every other model with a
  // world model). Its labels are those of the explicit setting the model would want.
  // false: no world model in this session: observe then only keeps the frame for the forecast
  // (no tokenizer, no world step; last_tokens() stays empty, encode() still tokenises on
  // request), the arena holds no world-model state, and forecasts of tokens or token logits are
  // refused (kFailedPrecondition). For a warp-only geometry head the labels do not change; for
  // an aligned model it is the ablation (the history vote through its prior). Refused at
  // creation for a model whose forecasts need the world model (the paper's variants, a
  // geometry head with token input).
  // true: run it even where the labels do not need it (tokens of a warp-only geometry model).
  std::optional<bool> world_model = std::nullopt;
  // Perception faults (docs/runtime.md "Perception faults"). A pose jump: the camera moved more
  // than pose_jump_translation_m or turned more than pose_jump_rotation_deg between two
  // observed frames (the benchmark's tracks move at most 0.38 m / 27 degrees per frame).
  PoseJumpPolicy pose_jump = PoseJumpPolicy::kReset;
  double pose_jump_translation_m = 1.0;
  double pose_jump_rotation_deg = 60.0;
  UnknownFramePolicy unknown_frame = UnknownFramePolicy::kSkip;
};

}  // namespace occwm
