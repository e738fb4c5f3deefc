#include "engine/session_state.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <new>
#include <stdexcept>
#include <string>
#include <string_view>

#include "engine/geo_exec.h"
#include "engine/log.h"
#include "engine/pose.h"
#include "engine/tokenizer_exec.h"
#include "engine/world_exec.h"
#include "kernels/aligned.h"
#include "kernels/gemm.h"
#include "kernels/isa.h"
#include "kernels/thread_pool.h"

namespace occwm::engine {
namespace {

using kernels::Isa;

constexpr int kMaxThreads = 1024;

void check_params(const SessionParams& p) {
  if (p.threads < 1 || p.threads > kMaxThreads)
    throw std::invalid_argument("SessionParams.threads must be 1.." + std::to_string(kMaxThreads));
  if (p.max_rollout < 0) throw std::invalid_argument("SessionParams.max_rollout must be >= 0");
  if (p.pose_jump != PoseJumpPolicy::kReset && p.pose_jump != PoseJumpPolicy::kRefuse &&
      p.pose_jump != PoseJumpPolicy::kIgnore)
    throw std::invalid_argument("SessionParams.pose_jump is not a PoseJumpPolicy value");
  if (!(p.pose_jump_translation_m > 0.0) || !(p.pose_jump_rotation_deg > 0.0) ||
      !std::isfinite(p.pose_jump_translation_m) || !std::isfinite(p.pose_jump_rotation_deg))
    throw std::invalid_argument(
        "SessionParams.pose_jump_translation_m / _rotation_deg must be > 0");
  if (p.unknown_frame != UnknownFramePolicy::kSkip &&
      p.unknown_frame != UnknownFramePolicy::kObserve)
    throw std::invalid_argument("SessionParams.unknown_frame is not an UnknownFramePolicy value");
}

double mib(std::size_t bytes) { return static_cast<double>(bytes) / (1024.0 * 1024.0); }

// Whether the session runs the world model (SessionParams::world_model).
bool session_world(const Prepared& p, const SessionParams& params) {
  if (!params.world_model.has_value()) return p.world_by_default();
  if (*params.world_model || !p.has_world) return p.has_world;
  // An aligned model without its world model is its ablation: the vote through its prior.
  if (p.has_aligned) return false;
  if (!p.has_geo || p.geo.token_input) {
    throw std::invalid_argument(
        "SessionParams.world_model = false: this model forecasts through its world model (only "
        "a geometry head without token input forecasts without it)");
  }
  return false;
}

}  // namespace

Isa resolve_isa(KernelIsa requested) {
  if (requested == KernelIsa::kAuto) {
    if (const char* env = std::getenv("OCCWM_ISA"); env != nullptr && *env != '\0') {
      Isa isa = Isa::kPortable;
      if (!kernels::parse_isa(env, &isa)) {
        logger().warn("OCCWM_ISA={} is not one of portable, avx2, avx512; ignored", env);
      } else if (!kernels::isa_supported(isa)) {
        logger().warn("OCCWM_ISA={}: not supported by this CPU; using portable kernels", env);
        return Isa::kPortable;
      } else {
        return isa;
      }
    }
    return kernels::best_supported_isa();
  }
  if (requested != KernelIsa::kPortable && requested != KernelIsa::kAvx2 &&
      requested != KernelIsa::kAvx512)
    throw std::invalid_argument("SessionParams.isa is not a KernelIsa value");
  const Isa isa = requested;
  if (!kernels::isa_supported(isa)) {
    throw std::invalid_argument(std::string("kernel ISA ") + std::string(kernels::isa_name(isa)) +
                                " is not supported by this CPU");
  }
  return isa;
}

bool resolve_bf16(Precision requested) {
  if (requested == Precision::kAuto) {
    const char* env = std::getenv("OCCWM_PRECISION");
    if (env == nullptr || *env == '\0' || std::string_view(env) == "fp32") return false;
    if (std::string_view(env) == "bf16") return true;
    logger().warn("OCCWM_PRECISION={} is not one of fp32, bf16; ignored", env);
    return false;
  }
  if (requested != Precision::kFp32 && requested != Precision::kBf16)
    throw std::invalid_argument("SessionParams.precision is not a Precision value");
  return requested == Precision::kBf16;
}

ArenaBreakdown arena_breakdown(const Model& model, const SessionParams& params) {
  check_params(params);
  Buffers b;
  ArenaBreakdown r;
  r.total =
      plan_buffers(nullptr, model.prepared(), params.max_rollout,
                   session_world(model.prepared(), params), resolve_bf16(params.precision), &b);
  r.state = b.state_end - b.state_begin;
  r.rollout = b.rollout_end - b.rollout_begin;
  r.scratch = b.scratch_end - b.scratch_begin;
  r.encoder = b.encode_bytes;
  r.decoder = b.decode_bytes;
  r.world = b.world_bytes;
  return r;
}

void SessionState::ArenaDelete::operator()(std::byte* p) const noexcept {
  // Unsized: clang only provides the sized form with -fsized-deallocation.
  ::operator delete[](p, std::align_val_t{Session::kArenaAlignment});
}

SessionState::SessionState(std::shared_ptr<const Model> model, const SessionParams& params,
                           std::span<std::byte> arena)
    : model_(std::move(model)), owned_(nullptr, ArenaDelete{0}) {
  if (!model_) throw std::invalid_argument("Session: null model");
  check_params(params);
  p_ = &model_->prepared();
  params_ = params;
  exec_.threads = params.threads;
  exec_.isa = resolve_isa(params.isa);
  exec_.bf16 = resolve_bf16(params.precision);
  if (exec_.bf16 && !(exec_.isa == Isa::kAvx512 && kernels::avx512_bf16_supported())) {
    logger().warn(
        "session: bf16 without AVX512_BF16 ({} kernels): the portable bf16 kernel runs, "
        "much slower than fp32",
        kernels::isa_name(exec_.isa));
  }
  world_ = session_world(*p_, params);
  Buffers measure;
  arena_size_ = plan_buffers(nullptr, *p_, params.max_rollout, world_, exec_.bf16, &measure);
  if (arena.empty()) {
    owned_ = std::unique_ptr<std::byte[], ArenaDelete>(
        static_cast<std::byte*>(
            ::operator new[](arena_size_, std::align_val_t{Session::kArenaAlignment})),
        ArenaDelete{arena_size_});
    arena_ = owned_.get();
  } else {
    if (arena.size() < arena_size_) {
      throw std::invalid_argument("Session: the arena has " + std::to_string(arena.size()) +
                                  " bytes, this session needs " + std::to_string(arena_size_));
    }
    if (reinterpret_cast<std::uintptr_t>(arena.data()) % Session::kArenaAlignment != 0)
      throw std::invalid_argument("Session: the arena must be 64-byte aligned");
    arena_ = arena.data();
  }
  std::memset(arena_, 0, arena_size_);
  plan_buffers(arena_, *p_, params.max_rollout, world_, exec_.bf16, &b_);
  exec_.bf16_scratch = b_.bf16_inputs;
  exec_.bf16_scratch_len = b_.bf16_inputs_len;
  pool_ = std::make_unique<kernels::ThreadPool>(exec_.threads);
  cells_ = model_->token_count();
  voxels_ = model_->voxel_count();
  logger().info(
      "session: {} thread(s), {} kernels, {}, arena {:.1f} MiB (state {:.1f}, rollout {:.1f}, "
      "activations {:.1f})",
      exec_.threads, kernels::isa_name(exec_.isa), exec_.bf16 ? "bf16" : "fp32", mib(arena_size_),
      mib(b_.state_end - b_.state_begin), mib(b_.rollout_end - b_.rollout_begin),
      mib(b_.scratch_end - b_.scratch_begin));
}

SessionState::~SessionState() = default;

KernelIsa SessionState::isa() const noexcept { return exec_.isa; }

Precision SessionState::precision() const noexcept {
  return exec_.bf16 ? Precision::kBf16 : Precision::kFp32;
}

std::span<const std::int32_t> SessionState::last_tokens() const noexcept {
  if (frames_ == 0 || !world_ || !p_->has_tok) return {};
  return {b_.pending_tokens, static_cast<std::size_t>(cells_)};
}

Status SessionState::check_labels(std::span<const std::uint8_t> labels) const noexcept {
  if (labels.size() != static_cast<std::size_t>(voxels_)) {
    return Status::error(StatusCode::kInvalidArgument, "labels: %zu values, expected %d",
                         labels.size(), voxels_);
  }
  const int classes = p_->tok.classes;
  for (std::size_t i = 0; i < labels.size(); ++i) {
    const int v = labels[i];
    if (v >= classes && v != p_->tok.unknown_label) {
      return Status::error(StatusCode::kInvalidArgument,
                           "labels: voxel %zu is %d (expected 0..%d or %d)", i, v, classes - 1,
                           p_->tok.unknown_label);
    }
  }
  return Status::ok();
}

Status SessionState::check_tokens(std::span<const std::int32_t> tokens,
                                  const char* what) const noexcept {
  if (tokens.size() != static_cast<std::size_t>(cells_)) {
    return Status::error(StatusCode::kInvalidArgument, "%s: %zu tokens, expected %d", what,
                         tokens.size(), cells_);
  }
  for (std::size_t i = 0; i < tokens.size(); ++i) {
    if (tokens[i] < 0 || tokens[i] >= p_->tok.codes) {
      return Status::error(StatusCode::kInvalidArgument, "%s: token %zu is %d (expected 0..%d)",
                           what, i, tokens[i], p_->tok.codes - 1);
    }
  }
  return Status::ok();
}

Status SessionState::check_forecast(const ForecastBuffers& out, std::size_t k) const noexcept {
  const std::size_t v = static_cast<std::size_t>(voxels_), c = static_cast<std::size_t>(cells_);
  const std::size_t classes = static_cast<std::size_t>(p_->tok.classes);
  const std::size_t codes = static_cast<std::size_t>(p_->tok.codes);
  struct Want {
    const char* name;
    std::size_t got, per_frame;
  };
  for (const Want w : {Want{"labels", out.labels.size(), v},
                       Want{"class_probs", out.class_probs.size(), v * classes},
                       Want{"tokens", out.tokens.size(), c},
                       Want{"token_logits", out.token_logits.size(), c * codes}}) {
    if (w.got != 0 && w.got != k * w.per_frame) {
      return Status::error(StatusCode::kInvalidArgument,
                           "forecast %s: %zu values, expected %zu (%zu frame(s) x %zu) or none",
                           w.name, w.got, k * w.per_frame, k, w.per_frame);
    }
  }
  return Status::ok();
}

void SessionState::world_step(const std::int32_t* tokens, const float* cond, long f,
                              std::int32_t* out_tokens) noexcept {
  const StepInput in{tokens, cond, f, committed_};
  auto stage = [&]() noexcept {
    run_world_step(p_->world, b_.world, b_.world.enc, b_.world.dec, in, p_->tok.hx, p_->tok.hy,
                   out_tokens, exec_, trace_);
  };
  pool_->run(stage);
}

void SessionState::encode_into(const std::uint8_t* labels, std::int32_t* tokens) noexcept {
  auto stage = [&]() noexcept { run_encoder(p_->tok, b_.tok, labels, tokens, exec_, trace_); };
  pool_->run(stage);
}

void SessionState::decode_into(const std::int32_t* tokens, std::uint8_t* labels, float* probs,
                               float* logits) noexcept {
  auto stage = [&]() noexcept {
    run_decoder(p_->tok, b_.tok, tokens, labels, probs, logits, exec_, trace_);
  };
  pool_->run(stage);
}

void SessionState::commit_pending(const FramePose& next) noexcept {
  if (!world_ || frames_ == 0) return;
  float cond[kPoseDim];
  encode_pose(pending_pose_, next, cond);
  if (p_->has_aligned) {
    // The step's input is the history warped into the next grid: reused only for the very
    // pose the speculative step forecast.
    const bool same = head_valid_ && std::memcmp(&next, &head_pose_, sizeof next) == 0;
    if (!same) aligned_step(next, cond, committed_);
    ++committed_;
    head_valid_ = false;
    return;
  }
  const bool reuse =
      head_valid_ && (!p_->world.uses_pose || std::memcmp(cond, head_cond_, sizeof cond) == 0);
  if (!reuse) world_step(b_.pending_tokens, cond, committed_, b_.feed_tokens);
  ++committed_;
  head_valid_ = false;
}

void SessionState::append(const FramePose& pose) noexcept {
  pending_pose_ = pose;
  if (frames_ < std::numeric_limits<int>::max()) ++frames_;
}

Status SessionState::observe(std::span<const std::uint8_t> labels, const FramePose& pose) noexcept {
  if (Status s = check_labels(labels); !s) return s;
  if (Status s = check_pose(pose, "observe: pose"); !s) return s;
  bool proceed = true;
  if (Status s = admit(labels, pose, "observe", &proceed); !s || !proceed) return s;
  commit_pending(pose);
  // Tokens feed the world model only: a session without it keeps the frame and nothing else.
  if (world_ && p_->has_tok) encode_into(labels.data(), b_.pending_tokens);
  // The geometry head and the aligned model warp the observed frames themselves (unknown
  // voxels included).
  if (p_->has_geo || p_->has_aligned) std::memcpy(history_push(pose), labels.data(), labels.size());
  append(pose);
  return Status::ok();
}

namespace {
Status no_tokenizer(const char* what) {
  return Status::error(StatusCode::kUnsupported,
                       "%s: the model has no tokenizer (an aligned model observes labels)", what);
}
}  // namespace

Status SessionState::observe_tokens(std::span<const std::int32_t> tokens,
                                    const FramePose& pose) noexcept {
  if (!p_->has_tok) return no_tokenizer("observe_tokens");
  if (Status s = check_tokens(tokens, "observe_tokens"); !s) return s;
  if (Status s = check_pose(pose, "observe_tokens: pose"); !s) return s;
  bool proceed = true;
  if (Status s = admit({}, pose, "observe_tokens", &proceed); !s) return s;
  append_tokens(tokens, pose);
  return Status::ok();
}

void SessionState::append_tokens(std::span<const std::int32_t> tokens,
                                 const FramePose& pose) noexcept {
  commit_pending(pose);
  std::memmove(b_.pending_tokens, tokens.data(), tokens.size() * sizeof(std::int32_t));
  // Without labels, the geometry head warps the tokenizer's reconstruction of the tokens.
  if (p_->has_geo) decode_into(b_.pending_tokens, history_push(pose), nullptr, nullptr);
  append(pose);
}

Status SessionState::observe_forecast(std::span<const std::int32_t> tokens,
                                      std::span<const std::uint8_t> labels,
                                      const FramePose& pose) noexcept {
  if (!p_->has_tok) {
    // An aligned model fuses observed frames only (as its rollouts do): the forecast advances
    // the world model's pose stream and is not added to the history.
    if (!tokens.empty()) return no_tokenizer("observe_forecast (pass no tokens)");
    if (Status s = check_labels(labels); !s) return s;
    if (Status s = check_pose(pose, "observe_forecast: pose"); !s) return s;
    commit_pending(pose);
    append(pose);
    return Status::ok();
  }
  if (!p_->has_geo) {  // observe_tokens, but a forecast fed back is the caller's own plan: no
                       // fault policy applies
    if (Status s = check_tokens(tokens, "observe_forecast"); !s) return s;
    if (Status s = check_pose(pose, "observe_forecast: pose"); !s) return s;
    append_tokens(tokens, pose);
    return Status::ok();
  }
  // A warp-only head's session without the world model has no tokens to feed back.
  if (!world_ && !tokens.empty()) {
    return Status::error(StatusCode::kFailedPrecondition,
                         "observe_forecast: this session runs without the world model (pass no "
                         "tokens)");
  }
  if (world_) {
    if (Status s = check_tokens(tokens, "observe_forecast"); !s) return s;
  }
  if (Status s = check_labels(labels); !s) return s;
  if (Status s = check_pose(pose, "observe_forecast: pose"); !s) return s;
  commit_pending(pose);
  if (world_) std::memmove(b_.pending_tokens, tokens.data(), tokens.size() * sizeof(std::int32_t));
  // A head that fuses observations only (no rollout feedback) keeps its history of observed
  // frames: the forecast goes to the world model alone, as in a rollout.
  if (p_->geo.rollout_feedback) std::memcpy(history_push(pose), labels.data(), labels.size());
  append(pose);
  return Status::ok();
}

Status SessionState::rollout(std::span<const FramePose> poses,
                             const ForecastBuffers& out) noexcept {
  if (!p_->has_world)
    return Status::error(StatusCode::kUnsupported, "forecast: the model has no world model");
  if (frames_ == 0) {
    return Status::error(StatusCode::kFailedPrecondition,
                         "forecast: no frame observed yet (call observe first)");
  }
  if (!p_->has_tok && (!out.tokens.empty() || !out.token_logits.empty())) {
    return Status::error(StatusCode::kUnsupported,
                         "forecast: the model has no tokens (an aligned model forecasts labels "
                         "and class probabilities)");
  }
  if (!world_ && (!out.tokens.empty() || !out.token_logits.empty())) {
    return Status::error(StatusCode::kFailedPrecondition,
                         "forecast: tokens need the world model, which this session runs without "
                         "(SessionParams::world_model = false)");
  }
  const std::size_t k = poses.size();
  if (k == 0) return Status::error(StatusCode::kInvalidArgument, "rollout: no poses given");
  if (params_.max_rollout > 0 && k > static_cast<std::size_t>(params_.max_rollout)) {
    return Status::error(StatusCode::kOutOfRange,
                         "rollout: %zu steps, the session was planned for at most %d", k,
                         params_.max_rollout);
  }
  if (Status s = check_forecast(out, k); !s) return s;
  for (std::size_t j = 0; j < k; ++j) {
    char what[48];
    std::snprintf(what, sizeof what, "forecast: pose %zu", j);
    if (Status s = check_pose(poses[j], what); !s) return s;
  }
  const std::size_t v = static_cast<std::size_t>(voxels_), c = static_cast<std::size_t>(cells_);
  const std::size_t classes = static_cast<std::size_t>(p_->tok.classes);
  const std::size_t codes = static_cast<std::size_t>(p_->tok.codes);
  const bool decode = !out.labels.empty() || !out.class_probs.empty();
  if (p_->has_aligned) {
    // Every step forecasts from the observed history warped into its grid; the world model's
    // state runs on through the rollout's poses (speculatively: scratch rings).
    const FramePose* from = &pending_pose_;
    for (std::size_t j = 0; j < k; ++j) {
      float cond[kPoseDim];
      encode_pose(*from, poses[j], cond);
      aligned_step(poses[j], cond, committed_ + static_cast<long>(j));
      if (j == 0 && world_) {
        head_valid_ = true;
        head_pose_ = poses[0];
      }
      if (decode)
        aligned_finish(
            out.labels.empty() ? nullptr : out.labels.data() + j * v,
            out.class_probs.empty() ? nullptr : out.class_probs.data() + j * v * classes);
      from = &poses[j];
    }
    return Status::ok();
  }
  const bool geo = p_->has_geo && decode;
  const std::int32_t* in = b_.pending_tokens;
  const FramePose* prev = &pending_pose_;
  // A geometry head without token input forecasts from the warp alone: when the caller asks
  // for no tokens either, the speculative world steps are skipped (observe then runs the
  // committed one itself).
  const bool world =
      world_ && (!geo || p_->geo.token_input || !out.tokens.empty() || !out.token_logits.empty());
  for (std::size_t j = 0; j < k; ++j) {
    if (world) {
      float cond[kPoseDim];
      encode_pose(*prev, poses[j], cond);
      world_step(in, cond, committed_ + static_cast<long>(j), b_.feed_tokens);
      if (j == 0) {
        head_valid_ = true;
        std::memcpy(head_cond_, cond, sizeof cond);
      }
    }
    if (!out.tokens.empty())
      std::memcpy(out.tokens.data() + j * c, b_.feed_tokens, c * sizeof(std::int32_t));
    if (!out.token_logits.empty())
      std::memcpy(out.token_logits.data() + j * c * codes, b_.world.logits,
                  c * codes * sizeof(float));
    if (geo) {
      geo_forecast(j, poses, out.labels.empty() ? nullptr : out.labels.data() + j * v,
                   out.class_probs.empty() ? nullptr : out.class_probs.data() + j * v * classes);
    } else if (decode) {
      decode_into(b_.feed_tokens, out.labels.empty() ? nullptr : out.labels.data() + j * v,
                  out.class_probs.empty() ? nullptr : out.class_probs.data() + j * v * classes,
                  nullptr);
    }
    in = b_.feed_tokens;
    prev = &poses[j];
  }
  return Status::ok();
}

int SessionState::history_len() const noexcept {
  return p_->has_geo ? p_->geo.history : p_->has_aligned ? p_->aligned.history : 0;
}

void SessionState::aligned_step(const FramePose& to, const float* cond, long f) noexcept {
  const AlignedP& a = p_->aligned;
  const int h = a.history;
  kernels::GeoSource src[kMaxHistory];
  int count = 0;
  for (int i = 0; i < hist_count_ && i < kMaxHistory; ++i) {  // newest first
    const int slot = (hist_newest_ - i + h) % h;
    src[count++] = {
        b_.hist_labels + static_cast<std::size_t>(slot) * static_cast<std::size_t>(voxels_),
        geo_warp(b_.hist_pose[slot], to, a.voxel_size)};
  }
  const AlignedBufs& ab = b_.aligned;
  auto stage = [&]() noexcept {
    kernels::aligned_inputs(src, count, a.shape, a.prior, ab.features, ab.prior, ab.known, exec_);
    trace_map(trace_, "aligned.features", true, f,
              {ab.features, a.shape.cells_x(), a.shape.cells_y(), 0, a.shape.features(),
               a.shape.features()});
    if (world_) {
      const StepInput in{nullptr, cond, f, committed_, &a, &ab};
      run_world_step(p_->world, b_.world, b_.world.enc, b_.world.dec, in, p_->tok.hx, p_->tok.hy,
                     nullptr, exec_, trace_);
    }
  };
  pool_->run(stage);
}

void SessionState::aligned_finish(std::uint8_t* labels, float* probs) noexcept {
  const AlignedP& a = p_->aligned;
  const AlignedBufs& ab = b_.aligned;
  const int k = a.shape.classes;
  auto stage = [&]() noexcept {
    // Without voxel-context blocks the fusion MLP runs per voxel inside the finish (its output
    // not stored): fusion.output stays nullptr.
    kernels::AlignedFusion fusion = a.fusion;
    if (world_ && a.has_fusion && !a.fusion_blocks.empty()) {
      // The fusion MLP as GEMMs over every voxel, the voxel-context blocks on its hidden volume.
      const int in = a.fusion.inputs(k), hid = a.fusion.hidden;
      kernels::aligned_fusion_inputs(ab.decoded, ab.prior, ab.known, a.shape, a.fusion.known_input,
                                     ab.xin, exec_);
      kernels::linear(a.fusion_in.view(), voxels_, ab.xin, in, ab.h0, hid, kernels::Act::kRelu,
                      exec_);
      const float* h =
          a.fusion_blocks.empty()
              ? ab.h0
              : run_separable_blocks(a.fusion_blocks, ab.h0, ab.h1, ab.u, a.shape.nx, a.shape.ny,
                                     a.shape.nz, hid, committed_, exec_, trace_);
      kernels::linear(a.fusion_out.view(), voxels_, h, hid, ab.fout, k, kernels::Act::kNone, exec_);
      fusion.output = ab.fout;
    }
    kernels::aligned_finish(world_ ? ab.decoded : nullptr, ab.prior, ab.known, a.shape,
                            a.prior_scale, a.gate_power, a.has_fusion ? &fusion : nullptr, k,
                            probs != nullptr ? ab.logits : nullptr, labels, exec_);
    if (probs != nullptr) kernels::softmax_rows(voxels_, k, ab.logits, probs, exec_);
    const int row = a.shape.nz * k;
    if (probs != nullptr)
      trace_map(trace_, "aligned.logits", true, committed_,
                {ab.logits, a.shape.nx, a.shape.ny, 0, row, row});
  };
  pool_->run(stage);
}

std::uint8_t* SessionState::history_push(const FramePose& pose) noexcept {
  const int h = history_len();
  hist_newest_ = hist_count_ == 0 ? 0 : (hist_newest_ + 1) % h;
  if (hist_count_ < h) ++hist_count_;
  b_.hist_pose[hist_newest_] = pose;
  return b_.hist_labels +
         static_cast<std::size_t>(hist_newest_) * static_cast<std::size_t>(voxels_);
}

void SessionState::geo_forecast(std::size_t step, std::span<const FramePose> poses,
                                std::uint8_t* labels, float* probs) noexcept {
  const std::uint8_t* token_class = nullptr;
  if (p_->geo.token_input) {
    decode_into(b_.feed_tokens, b_.geo_tok, nullptr, nullptr);
    token_class = b_.geo_tok;
  }
  const FramePose& to = poses[step];
  const int h = p_->geo.history;
  kernels::GeoSource src[kMaxHistory];
  int count = 0;
  if (p_->geo.rollout_feedback && step > 0) {
    // A feedback rollout warps its previous forecast (history 1: prepare() checks).
    src[count++] = {b_.geo_prev, geo_warp(poses[step - 1], to, p_->geo.voxel_size)};
  } else {
    // The observed frames, newest first, each warped from its own pose.
    for (int a = 0; a < hist_count_ && a < kMaxHistory; ++a) {
      const int slot = (hist_newest_ - a + h) % h;
      src[count++] = {
          b_.hist_labels + static_cast<std::size_t>(slot) * static_cast<std::size_t>(voxels_),
          geo_warp(b_.hist_pose[slot], to, p_->geo.voxel_size)};
    }
  }
  // The forecast's classes always land in geo_prev: a feedback rollout's next step warps them.
  // The head reads its sources (possibly geo_prev itself) only in its first kernel, before it
  // writes.
  auto stage = [&]() noexcept {
    run_geo_head(p_->geo, p_->tok, b_.geo, src, count, token_class, b_.geo_prev, probs,
                 committed_ + static_cast<long>(step), exec_, trace_);
  };
  pool_->run(stage);
  if (labels != nullptr) std::memcpy(labels, b_.geo_prev, static_cast<std::size_t>(voxels_));
}

Status SessionState::encode(std::span<const std::uint8_t> labels,
                            std::span<std::int32_t> tokens) noexcept {
  if (!p_->has_tok) return no_tokenizer("encode");
  if (Status s = check_labels(labels); !s) return s;
  if (tokens.size() != static_cast<std::size_t>(cells_)) {
    return Status::error(StatusCode::kInvalidArgument, "encode: tokens buffer has %zu, expected %d",
                         tokens.size(), cells_);
  }
  encode_into(labels.data(), tokens.data());
  return Status::ok();
}

Status SessionState::decode(std::span<const std::int32_t> tokens, std::span<std::uint8_t> labels,
                            std::span<float> probs, std::span<float> logits) noexcept {
  if (!p_->has_tok) return no_tokenizer("decode");
  if (Status s = check_tokens(tokens, "decode"); !s) return s;
  const std::size_t v = static_cast<std::size_t>(voxels_);
  const std::size_t vc = v * static_cast<std::size_t>(p_->tok.classes);
  if (!labels.empty() && labels.size() != v)
    return Status::error(StatusCode::kInvalidArgument,
                         "decode: labels buffer has %zu, expected %zu", labels.size(), v);
  if (!probs.empty() && probs.size() != vc)
    return Status::error(StatusCode::kInvalidArgument,
                         "decode: class_probs buffer has %zu, expected %zu", probs.size(), vc);
  if (!logits.empty() && logits.size() != vc)
    return Status::error(StatusCode::kInvalidArgument,
                         "decode: class_logits buffer has %zu, expected %zu", logits.size(), vc);
  if (labels.empty() && probs.empty() && logits.empty()) return Status::ok();
  // The tokens may live in the caller's memory only; copy them out of the way of the scratch.
  std::memmove(b_.feed_tokens, tokens.data(), tokens.size() * sizeof(std::int32_t));
  decode_into(b_.feed_tokens, labels.empty() ? nullptr : labels.data(),
              probs.empty() ? nullptr : probs.data(), logits.empty() ? nullptr : logits.data());
  return Status::ok();
}

Status SessionState::admit(std::span<const std::uint8_t> labels, const FramePose& pose,
                           const char* what, bool* proceed) noexcept {
  *proceed = true;
  if (!labels.empty() && params_.unknown_frame == UnknownFramePolicy::kSkip) {
    const std::uint8_t unknown = static_cast<std::uint8_t>(p_->tok.unknown_label);
    bool all_unknown = true;
    for (const std::uint8_t v : labels) {
      if (v != unknown) {
        all_unknown = false;
        break;
      }
    }
    if (all_unknown) {
      ++faults_.unknown_frames_skipped;
      last_observe_ = ObserveOutcome::kSkippedUnknown;
      *proceed = false;
      return Status::ok();
    }
  }
  if (frames_ > 0 && params_.pose_jump != PoseJumpPolicy::kIgnore) {
    double rel[16];
    relative_transform(pending_pose_.cam_to_world, pose.cam_to_world, rel);
    const double dist = std::sqrt(rel[3] * rel[3] + rel[7] * rel[7] + rel[11] * rel[11]);
    const double cos_angle = std::clamp((rel[0] + rel[5] + rel[10] - 1.0) / 2.0, -1.0, 1.0);
    const double deg = std::acos(cos_angle) * 57.29577951308232;
    if (dist > params_.pose_jump_translation_m || deg > params_.pose_jump_rotation_deg) {
      if (params_.pose_jump == PoseJumpPolicy::kRefuse) {
        ++faults_.pose_jumps_refused;
        return Status::error(StatusCode::kFailedPrecondition,
                             "%s: the camera moved %.3g m and turned %.3g degrees since the last "
                             "frame (limits %.3g m, %.3g degrees): a relocalisation? Reset the "
                             "session or raise SessionParams.pose_jump_* limits",
                             what, dist, deg, params_.pose_jump_translation_m,
                             params_.pose_jump_rotation_deg);
      }
      const FaultCounters kept = faults_;
      reset();
      faults_ = kept;
      ++faults_.pose_jump_resets;
      last_observe_ = ObserveOutcome::kResetByPoseJump;
      return Status::ok();
    }
  }
  last_observe_ = ObserveOutcome::kObserved;
  return Status::ok();
}

void SessionState::reset() noexcept {
  frames_ = 0;
  committed_ = 0;
  head_valid_ = false;
  hist_count_ = 0;
  hist_newest_ = 0;
  last_observe_ = ObserveOutcome::kNone;
  std::memset(arena_ + b_.state_begin, 0, b_.state_end - b_.state_begin);
}

}  // namespace occwm::engine
