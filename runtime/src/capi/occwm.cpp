// The C API (occwm/occwm.h): handles around the C++ objects, every entry point a try/catch
// firewall that turns exceptions into a status and a message.
#include "occwm/occwm.h"

#include <atomic>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <mutex>
#include <new>
#include <span>
#include <stdexcept>
#include <vector>

#include "capi/internal.h"
#include "occwm/error.h"
#include "occwm/limits.h"
#include "occwm/model.h"
#include "occwm/model_graph.h"
#include "occwm/runtime_log.h"
#include "occwm/session.h"

struct occwm_model {
  std::shared_ptr<const occwm::Model> model;
};

struct occwm_session {
  std::unique_ptr<occwm::Session> session;
  char last_error[occwm::Status::kMessageCapacity] = {};
};

namespace {

constexpr std::size_t kMessage = occwm::Status::kMessageCapacity;
thread_local char t_last_error[kMessage] = {};
std::atomic<bool> g_level_set{false};

// The C API is silent unless the embedder asks for logs.
void quiet_by_default() noexcept {
  static std::once_flag once;
  try {
    std::call_once(once, [] {
      if (!g_level_set.load()) occwm::set_log_level(occwm::LogLevel::kOff);
    });
  } catch (...) {
  }
}

occwm_status fail(occwm_status code, const char* message, occwm_session* s = nullptr) noexcept {
  std::snprintf(t_last_error, kMessage, "%s", message);
  if (s) std::snprintf(s->last_error, kMessage, "%s", message);
  return code;
}

occwm_status from_status(const occwm::Status& st, occwm_session* s) noexcept {
  if (st.is_ok()) return OCCWM_OK;
  occwm_status code = OCCWM_INTERNAL;
  switch (st.code()) {
    case occwm::StatusCode::kOk:
      return OCCWM_OK;
    case occwm::StatusCode::kInvalidArgument:
      code = OCCWM_INVALID_ARGUMENT;
      break;
    case occwm::StatusCode::kFailedPrecondition:
      code = OCCWM_FAILED_PRECONDITION;
      break;
    case occwm::StatusCode::kOutOfRange:
      code = OCCWM_OUT_OF_RANGE;
      break;
    case occwm::StatusCode::kUnsupported:
      code = OCCWM_UNSUPPORTED;
      break;
    case occwm::StatusCode::kInternal:
      code = OCCWM_INTERNAL;
      break;
  }
  return fail(code, st.message(), s);
}

// Runs f, mapping any exception to a status.
template <class F>
occwm_status guarded(F&& f, occwm_session* s = nullptr) noexcept {
  quiet_by_default();
  try {
    return f();
  } catch (const occwm::FormatError& e) {
    return fail(OCCWM_FORMAT_ERROR, e.what(), s);
  } catch (const occwm::IoError& e) {
    return fail(OCCWM_IO_ERROR, e.what(), s);
  } catch (const std::bad_alloc&) {
    return fail(OCCWM_OUT_OF_MEMORY, "out of memory", s);
  } catch (const std::invalid_argument& e) {
    return fail(OCCWM_INVALID_ARGUMENT, e.what(), s);
  } catch (const std::exception& e) {
    return fail(OCCWM_INTERNAL, e.what(), s);
  } catch (...) {
    return fail(OCCWM_INTERNAL, "unknown exception", s);
  }
}

occwm_status null_arg(const char* what, occwm_session* s = nullptr) noexcept {
  char msg[96];
  std::snprintf(msg, sizeof msg, "%s must not be NULL", what);
  return fail(OCCWM_INVALID_ARGUMENT, msg, s);
}

// nullptr, or what is wrong with the caller's params.
const char* read_params(const occwm_session_params* p, occwm::SessionParams* out) noexcept {
  if (p == nullptr) return nullptr;  // defaults
  // Callers built before `precision` existed pass the shorter struct: it means auto.
  if (p->struct_size < offsetof(occwm_session_params, precision))
    return "params.struct_size is too small (call occwm_session_params_default)";
  out->threads = p->threads;
  out->max_rollout = p->max_rollout;
  out->isa = static_cast<occwm::KernelIsa>(p->isa);
  if (p->struct_size >= offsetof(occwm_session_params, skip_world_model))
    out->precision = static_cast<occwm::Precision>(p->precision);
  // Three generations of the struct: without skip_world_model (the model decides), with it
  // alone (0 = on, 1 = off, as its callers were told), with world_model (skip = 1 still means
  // off where world_model is AUTO).
  const bool has_skip = p->struct_size >= offsetof(occwm_session_params, world_model);
  const bool has_world = p->struct_size >= offsetof(occwm_session_params, pose_jump);
  if (p->struct_size >= sizeof(occwm_session_params)) {  // the perception-fault policies
    out->pose_jump = static_cast<occwm::PoseJumpPolicy>(p->pose_jump);
    out->unknown_frame = static_cast<occwm::UnknownFramePolicy>(p->unknown_frame);
    out->pose_jump_translation_m = p->pose_jump_translation_m;
    out->pose_jump_rotation_deg = p->pose_jump_rotation_deg;
  }
  const int32_t world = has_world ? p->world_model : OCCWM_WORLD_MODEL_AUTO;
  if (world == OCCWM_WORLD_MODEL_ON) {
    out->world_model = true;
  } else if (world == OCCWM_WORLD_MODEL_OFF) {
    out->world_model = false;
  } else if (world != OCCWM_WORLD_MODEL_AUTO) {
    return "params.world_model must be OCCWM_WORLD_MODEL_AUTO, _ON or _OFF";
  } else if (has_skip && p->skip_world_model != 0) {
    out->world_model = false;
  } else if (has_skip && !has_world) {
    out->world_model = true;
  }
  return nullptr;
}

occwm::FramePose to_pose(const occwm_pose& p) noexcept {
  occwm::FramePose f;
  std::memcpy(f.cam_to_world.data(), p.cam_to_world, sizeof p.cam_to_world);
  std::memcpy(f.grid_to_world.data(), p.grid_to_world, sizeof p.grid_to_world);
  return f;
}

// A (pointer, size) pair as a span; a NULL pointer with a nonzero size is an error.
template <class T>
bool as_span(T* data, std::size_t size, std::span<T>* out) noexcept {
  if (data == nullptr) {
    *out = {};
    return size == 0;
  }
  *out = std::span<T>(data, size);
  return true;
}

bool to_buffers(const occwm_forecast* f, occwm::ForecastBuffers* out) noexcept {
  if (f == nullptr) return true;
  return as_span(f->labels, f->labels_size, &out->labels) &&
         as_span(f->class_probs, f->class_probs_size, &out->class_probs) &&
         as_span(f->tokens, f->tokens_size, &out->tokens) &&
         as_span(f->token_logits, f->token_logits_size, &out->token_logits);
}

}  // namespace

occwm_model* occwm::wrap_model_for_c(std::shared_ptr<const Model> model) {
  auto* m = new occwm_model;
  m->model = std::move(model);
  return m;
}

extern "C" {

const char* occwm_version(void) { return OCCWM_VERSION_STRING; }
int occwm_api_version(void) { return OCCWM_API_VERSION; }

const char* occwm_status_name(occwm_status status) {
  switch (status) {
    case OCCWM_OK:
      return "ok";
    case OCCWM_INVALID_ARGUMENT:
      return "invalid argument";
    case OCCWM_FAILED_PRECONDITION:
      return "failed precondition";
    case OCCWM_OUT_OF_RANGE:
      return "out of range";
    case OCCWM_UNSUPPORTED:
      return "unsupported";
    case OCCWM_INTERNAL:
      return "internal error";
    case OCCWM_FORMAT_ERROR:
      return "format error";
    case OCCWM_IO_ERROR:
      return "i/o error";
    case OCCWM_OUT_OF_MEMORY:
      return "out of memory";
  }
  return "unknown status";
}

const char* occwm_last_error(void) { return t_last_error; }

void occwm_set_log_level(int level) {
  if (level < 0) level = 0;
  if (level > 6) level = 6;
  g_level_set = true;
  occwm::set_log_level(static_cast<occwm::LogLevel>(level));
}

occwm_status occwm_model_load(const char* path, occwm_model** out) {
  return occwm_model_load_ex(path, 0u, out);
}

occwm_status occwm_model_load_ex(const char* path, uint32_t flags, occwm_model** out) {
  if (out == nullptr) return null_arg("out");
  *out = nullptr;
  if (path == nullptr) return null_arg("path");
  if ((flags & ~OCCWM_LOAD_COPY) != 0u) {
    char msg[96];
    std::snprintf(msg, sizeof msg, "occwm_model_load_ex: unknown flags 0x%x",
                  static_cast<unsigned>(flags & ~OCCWM_LOAD_COPY));
    return fail(OCCWM_INVALID_ARGUMENT, msg);
  }
  return guarded([&] {
    auto m = std::make_unique<occwm_model>();
    occwm::LoadOptions opts;
    opts.mode = (flags & OCCWM_LOAD_COPY) != 0u ? occwm::LoadMode::kCopy : occwm::LoadMode::kMap;
    m->model = occwm::Model::load(path, opts);
    *out = m.release();
    return OCCWM_OK;
  });
}

occwm_status occwm_model_load_from_memory(const void* data, size_t size, occwm_model** out) {
  if (out == nullptr) return null_arg("out");
  *out = nullptr;
  if (data == nullptr) return null_arg("data");
  return guarded([&] {
    auto m = std::make_unique<occwm_model>();
    m->model = occwm::Model::load_from_memory(
        std::span<const std::uint8_t>(static_cast<const std::uint8_t*>(data), size));
    *out = m.release();
    return OCCWM_OK;
  });
}

void occwm_model_free(occwm_model* model) { delete model; }

occwm_status occwm_model_get_info(const occwm_model* model, occwm_model_info* info) {
  if (model == nullptr) return null_arg("model");
  if (info == nullptr) return null_arg("info");
  return guarded([&] {
    const occwm::Model& m = *model->model;
    const auto& t = m.graph().tokenizer;
    *info = {};
    for (int i = 0; i < 3; ++i) info->grid[i] = t.grid[i];
    info->voxel_count = m.voxel_count();
    info->token_grid[0] = t.token_hw[0];
    info->token_grid[1] = t.token_hw[1];
    info->token_count = m.token_count();
    info->codebook_size = m.codebook_size();
    info->num_classes = m.num_classes();
    info->has_world_model = m.has_world_model() ? 1 : 0;
    info->uses_pose = m.uses_pose() ? 1 : 0;
    info->history_window = m.history_window();
    return OCCWM_OK;
  });
}

static_assert(static_cast<int>(occwm::HeadKind::kTokens) == OCCWM_HEAD_TOKENS &&
                  static_cast<int>(occwm::HeadKind::kGeometry) == OCCWM_HEAD_GEOMETRY &&
                  static_cast<int>(occwm::HeadKind::kAligned) == OCCWM_HEAD_ALIGNED,
              "occwm_head_kind follows occwm::HeadKind");

occwm_status occwm_model_head_kind(const occwm_model* model, int32_t* kind) {
  if (model == nullptr) return null_arg("model");
  if (kind == nullptr) return null_arg("kind");
  *kind = static_cast<int32_t>(model->model->head_kind());
  return OCCWM_OK;
}

void occwm_session_params_default(occwm_session_params* params) {
  if (params == nullptr) return;
  const occwm::SessionParams d;
  params->struct_size = sizeof(occwm_session_params);
  params->threads = d.threads;
  params->max_rollout = d.max_rollout;
  params->isa = static_cast<int32_t>(d.isa);
  params->precision = static_cast<int32_t>(d.precision);
  params->skip_world_model = 0;
  params->world_model = !d.world_model.has_value() ? OCCWM_WORLD_MODEL_AUTO
                        : *d.world_model           ? OCCWM_WORLD_MODEL_ON
                                                   : OCCWM_WORLD_MODEL_OFF;
  params->pose_jump = static_cast<int32_t>(d.pose_jump);
  params->unknown_frame = static_cast<int32_t>(d.unknown_frame);
  params->pose_jump_translation_m = d.pose_jump_translation_m;
  params->pose_jump_rotation_deg = d.pose_jump_rotation_deg;
}

occwm_status occwm_session_arena_size(const occwm_model* model, const occwm_session_params* params,
                                      size_t* bytes) {
  if (model == nullptr) return null_arg("model");
  if (bytes == nullptr) return null_arg("bytes");
  occwm::SessionParams p;
  if (const char* bad = read_params(params, &p)) return fail(OCCWM_INVALID_ARGUMENT, bad);
  return guarded([&] {
    *bytes = occwm::Session::arena_bytes(*model->model, p);
    return OCCWM_OK;
  });
}

occwm_status occwm_session_create(const occwm_model* model, const occwm_session_params* params,
                                  void* arena, size_t arena_size, occwm_session** out) {
  if (out == nullptr) return null_arg("out");
  *out = nullptr;
  if (model == nullptr) return null_arg("model");
  occwm::SessionParams p;
  if (const char* bad = read_params(params, &p)) return fail(OCCWM_INVALID_ARGUMENT, bad);
  if (arena == nullptr && arena_size != 0)
    return fail(OCCWM_INVALID_ARGUMENT, "arena is NULL but arena_size is not 0");
  return guarded([&] {
    auto s = std::make_unique<occwm_session>();
    if (arena == nullptr) {
      s->session = std::make_unique<occwm::Session>(model->model, p);
    } else {
      s->session = std::make_unique<occwm::Session>(
          model->model, p, std::span<std::byte>(static_cast<std::byte*>(arena), arena_size));
    }
    *out = s.release();
    return OCCWM_OK;
  });
}

void occwm_session_free(occwm_session* session) { delete session; }

occwm_status occwm_session_observe(occwm_session* session, const uint8_t* labels, size_t count,
                                   const occwm_pose* pose) {
  if (session == nullptr) return null_arg("session");
  if (labels == nullptr) return null_arg("labels", session);
  if (pose == nullptr) return null_arg("pose", session);
  return from_status(session->session->observe({labels, count}, to_pose(*pose)), session);
}

occwm_status occwm_session_observe_tokens(occwm_session* session, const int32_t* tokens,
                                          size_t count, const occwm_pose* pose) {
  if (session == nullptr) return null_arg("session");
  if (tokens == nullptr) return null_arg("tokens", session);
  if (pose == nullptr) return null_arg("pose", session);
  return from_status(session->session->observe_tokens({tokens, count}, to_pose(*pose)), session);
}

occwm_status occwm_session_observe_forecast(occwm_session* session, const int32_t* tokens,
                                            size_t token_count, const uint8_t* labels,
                                            size_t label_count, const occwm_pose* pose) {
  if (session == nullptr) return null_arg("session");
  if (tokens == nullptr && token_count != 0) return null_arg("tokens", session);
  if (labels == nullptr && label_count != 0) return null_arg("labels", session);
  if (pose == nullptr) return null_arg("pose", session);
  return from_status(session->session->observe_forecast({tokens, token_count},
                                                        {labels, label_count}, to_pose(*pose)),
                     session);
}

occwm_status occwm_session_predict(occwm_session* session, const occwm_pose* next_pose,
                                   const occwm_forecast* out) {
  if (session == nullptr) return null_arg("session");
  if (next_pose == nullptr) return null_arg("next_pose", session);
  occwm::ForecastBuffers b;
  if (!to_buffers(out, &b))
    return fail(OCCWM_INVALID_ARGUMENT, "forecast: a NULL buffer with a nonzero size", session);
  return from_status(session->session->predict(to_pose(*next_pose), b), session);
}

occwm_status occwm_session_rollout(occwm_session* session, const occwm_pose* future_poses, size_t k,
                                   const occwm_forecast* out) {
  if (session == nullptr) return null_arg("session");
  if (future_poses == nullptr && k != 0) return null_arg("future_poses", session);
  occwm::ForecastBuffers b;
  if (!to_buffers(out, &b))
    return fail(OCCWM_INVALID_ARGUMENT, "forecast: a NULL buffer with a nonzero size", session);
  // The poses are converted in chunks on the stack (no allocation on the step path).
  constexpr std::size_t kChunk = occwm::kMaxCRolloutSteps;
  if (k > kChunk) {
    return fail(OCCWM_OUT_OF_RANGE, "rollout: at most 64 steps per call through the C API",
                session);
  }
  occwm::FramePose poses[kChunk];
  for (std::size_t i = 0; i < k; ++i) poses[i] = to_pose(future_poses[i]);
  return from_status(session->session->rollout(std::span(poses, k), b), session);
}

occwm_status occwm_session_encode(occwm_session* session, const uint8_t* labels, size_t label_count,
                                  int32_t* tokens, size_t token_count) {
  if (session == nullptr) return null_arg("session");
  if (labels == nullptr) return null_arg("labels", session);
  if (tokens == nullptr) return null_arg("tokens", session);
  return from_status(session->session->encode({labels, label_count}, {tokens, token_count}),
                     session);
}

occwm_status occwm_session_decode(occwm_session* session, const int32_t* tokens, size_t token_count,
                                  uint8_t* labels, size_t label_count, float* class_probs,
                                  size_t class_probs_size) {
  if (session == nullptr) return null_arg("session");
  if (tokens == nullptr) return null_arg("tokens", session);
  if (labels == nullptr) return null_arg("labels", session);
  if (class_probs == nullptr && class_probs_size != 0) return null_arg("class_probs", session);
  return from_status(session->session->decode({tokens, token_count}, {labels, label_count},
                                              {class_probs, class_probs_size}),
                     session);
}

occwm_status occwm_session_reset(occwm_session* session) {
  if (session == nullptr) return null_arg("session");
  session->session->reset();
  return OCCWM_OK;
}

occwm_status occwm_session_frames_observed(const occwm_session* session, int32_t* frames) {
  if (session == nullptr) return null_arg("session");
  if (frames == nullptr) return null_arg("frames");
  *frames = session->session->frames_observed();
  return OCCWM_OK;
}

occwm_status occwm_session_runs_world_model(const occwm_session* session, int32_t* runs) {
  if (session == nullptr) return null_arg("session");
  if (runs == nullptr) return null_arg("runs");
  *runs = session->session->runs_world_model() ? 1 : 0;
  return OCCWM_OK;
}

occwm_status occwm_session_last_observe(const occwm_session* session, int32_t* outcome) {
  if (session == nullptr) return null_arg("session");
  if (outcome == nullptr) return null_arg("outcome");
  *outcome = static_cast<int32_t>(session->session->last_observe());
  return OCCWM_OK;
}

occwm_status occwm_session_faults(const occwm_session* session, occwm_faults* faults) {
  if (session == nullptr) return null_arg("session");
  if (faults == nullptr) return null_arg("faults");
  const occwm::FaultCounters f = session->session->faults();
  faults->pose_jump_resets = f.pose_jump_resets;
  faults->pose_jumps_refused = f.pose_jumps_refused;
  faults->unknown_frames_skipped = f.unknown_frames_skipped;
  return OCCWM_OK;
}

occwm_status occwm_session_save_snapshot(occwm_session* session, const char* path) {
  if (session == nullptr) return null_arg("session");
  if (path == nullptr) return null_arg("path", session);
  return guarded(
      [&] {
        session->session->save_snapshot(std::filesystem::path(path));
        return OCCWM_OK;
      },
      session);
}

occwm_status occwm_session_restore_snapshot(occwm_session* session, const char* path) {
  if (session == nullptr) return null_arg("session");
  if (path == nullptr) return null_arg("path", session);
  return guarded(
      [&] {
        session->session->restore_snapshot(std::filesystem::path(path));
        return OCCWM_OK;
      },
      session);
}

occwm_status occwm_session_save_snapshot_to_memory(occwm_session* session, void* data,
                                                   size_t capacity, size_t* size) {
  if (session == nullptr) return null_arg("session");
  if (size == nullptr) return null_arg("size", session);
  return guarded(
      [&] {
        const std::vector<std::uint8_t> bytes = session->session->save_snapshot();
        *size = bytes.size();
        if (data == nullptr) return OCCWM_OK;
        if (capacity < bytes.size()) {
          char msg[128];
          std::snprintf(msg, sizeof msg, "snapshot: %zu bytes do not fit a buffer of %zu",
                        bytes.size(), capacity);
          return fail(OCCWM_OUT_OF_RANGE, msg, session);
        }
        std::memcpy(data, bytes.data(), bytes.size());
        return OCCWM_OK;
      },
      session);
}

occwm_status occwm_session_restore_snapshot_from_memory(occwm_session* session, const void* data,
                                                        size_t size) {
  if (session == nullptr) return null_arg("session");
  if (data == nullptr && size != 0) return null_arg("data", session);
  return guarded(
      [&] {
        session->session->restore_snapshot(
            std::span<const std::uint8_t>(static_cast<const std::uint8_t*>(data), size));
        return OCCWM_OK;
      },
      session);
}

const char* occwm_session_last_error(const occwm_session* session) {
  return session ? session->last_error : "session is NULL";
}

}  // extern "C"
