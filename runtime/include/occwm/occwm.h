/* The occwm C API: a thin firewall over the C++ runtime (model.h, session.h) for firmware-like
 * embedders. Opaque handles, status codes with a message, caller-provided arena and output
 * buffers. No C++ exception ever crosses it; the library logs nothing unless
 * occwm_set_log_level() is called.
 *
 * Example (tests/cpp/c_header_example.c compiles these lines as they stand and runs them on the
 * shipped default model):
 *
 *   occwm_model* model;
 *   if (occwm_model_load("model.occwm", &model) != OCCWM_OK) {
 *     puts(occwm_last_error());
 *     return 1;
 *   }
 *   occwm_model_info info;
 *   occwm_model_get_info(model, &info);  // info.voxel_count voxels a frame
 *   occwm_session_params p;
 *   occwm_session_params_default(&p);
 *   size_t bytes;
 *   occwm_session_arena_size(model, &p, &bytes);
 *   void* arena = aligned_alloc(64, (bytes + 63) / 64 * 64);  // or a static 64-byte aligned buffer
 *   occwm_session* s;
 *   occwm_session_create(model, &p, arena, bytes, &s);
 *   occwm_session_observe(s, labels, info.voxel_count, &pose);  // every frame
 *   occwm_forecast f = {0};
 *   f.labels = out;  // info.voxel_count bytes
 *   f.labels_size = info.voxel_count;
 *   if (occwm_session_predict(s, &next_pose, &f) != OCCWM_OK) puts(occwm_session_last_error(s));
 *   occwm_session_free(s);
 *   free(arena);
 *   occwm_model_free(model);
 *
 * Every call returns an occwm_status; when it is not OCCWM_OK the message is in
 * occwm_last_error() (this thread's last failure) and, for a session call, also in
 * occwm_session_last_error(session).
 *
 * Threading: a model may be shared by sessions in any threads; a session is used by one thread
 * at a time. Step calls (observe, predict, rollout, reset) allocate nothing.
 * Semantics of every call: the C++ header occwm/session.h.
 */
#ifndef OCCWM_OCCWM_H_
#define OCCWM_OCCWM_H_

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define OCCWM_API_VERSION 1

typedef enum occwm_status {
  OCCWM_OK = 0,
  OCCWM_INVALID_ARGUMENT = 1,    /* bad pointer, size, label, token or pose */
  OCCWM_FAILED_PRECONDITION = 2, /* wrong order, e.g. predict before any observe */
  OCCWM_OUT_OF_RANGE = 3,        /* beyond what the session was planned for */
  OCCWM_UNSUPPORTED = 4,         /* e.g. forecasting with a tokenizer-only model */
  OCCWM_INTERNAL = 5,
  OCCWM_FORMAT_ERROR = 6, /* the model file is damaged or not supported */
  OCCWM_IO_ERROR = 7,
  OCCWM_OUT_OF_MEMORY = 8
} occwm_status;

typedef struct occwm_model occwm_model;
typedef struct occwm_session occwm_session;

typedef enum occwm_isa {
  OCCWM_ISA_AUTO = 0, /* best the CPU has; the environment variable OCCWM_ISA may override */
  OCCWM_ISA_PORTABLE = 1,
  OCCWM_ISA_AVX2 = 2,
  OCCWM_ISA_AVX512 = 3
} occwm_isa;

typedef enum occwm_precision {
  OCCWM_PRECISION_AUTO = 0, /* fp32; the environment variable OCCWM_PRECISION may override */
  OCCWM_PRECISION_FP32 = 1,
  OCCWM_PRECISION_BF16 = 2 /* bf16 operands, fp32 sums (AVX512_BF16 where the CPU has it) */
} occwm_precision;

/* Whether a session runs the world model. AUTO: what the model's forecast needs
 * (SessionParams::world_model unset). OFF: a warp-only geometry head's labels unchanged, an
 * aligned model's ablation; refused for a model that forecasts through its world model. */
typedef enum occwm_world_model {
  OCCWM_WORLD_MODEL_AUTO = 0,
  OCCWM_WORLD_MODEL_ON = 1,
  OCCWM_WORLD_MODEL_OFF = 2
} occwm_world_model;

/* Perception faults (SessionParams in occwm/session.h, docs/runtime.md "Perception faults"). */
typedef enum occwm_pose_jump {
  OCCWM_POSE_JUMP_RESET = 0,  /* forget the history, the frame starts a new stream (reported) */
  OCCWM_POSE_JUMP_REFUSE = 1, /* refuse the observe: OCCWM_FAILED_PRECONDITION, unchanged */
  OCCWM_POSE_JUMP_IGNORE = 2  /* no check */
} occwm_pose_jump;

typedef enum occwm_unknown_frame {
  OCCWM_UNKNOWN_FRAME_SKIP = 0,   /* an all-unknown frame is not observed (reported) */
  OCCWM_UNKNOWN_FRAME_OBSERVE = 1 /* observed as any other */
} occwm_unknown_frame;

typedef enum occwm_observe_outcome {
  OCCWM_OBSERVE_NONE = 0, /* nothing observed since creation / reset */
  OCCWM_OBSERVE_OBSERVED = 1,
  OCCWM_OBSERVE_RESET_BY_POSE_JUMP = 2,
  OCCWM_OBSERVE_SKIPPED_UNKNOWN = 3
} occwm_observe_outcome;

typedef struct occwm_faults {
  int32_t pose_jump_resets;
  int32_t pose_jumps_refused;
  int32_t unknown_frames_skipped;
} occwm_faults;

typedef struct occwm_session_params {
  uint32_t struct_size;     /* sizeof(occwm_session_params), set by occwm_session_params_default */
  int32_t threads;          /* kernel threads, >= 1 (results do not depend on it) */
  int32_t max_rollout;      /* longest rollout planned for (predict = 1); 0 = any length */
  int32_t isa;              /* occwm_isa */
  int32_t precision;        /* occwm_precision (absent from structs of 0.1 callers: auto) */
  int32_t skip_world_model; /* superseded by world_model; 1: off (as OCCWM_WORLD_MODEL_OFF) where
                               world_model is AUTO; 0 in a struct without world_model: on */
  int32_t world_model;      /* occwm_world_model (absent from older callers: skip_world_model) */
  /* Perception faults (absent from older callers: the defaults below). */
  int32_t pose_jump;              /* occwm_pose_jump (RESET) */
  int32_t unknown_frame;          /* occwm_unknown_frame (SKIP) */
  double pose_jump_translation_m; /* a jump: the camera moved more than this (1.0 m) */
  double pose_jump_rotation_deg;  /* or turned more than this (60 degrees) between frames */
} occwm_session_params;

/* Row-major 4x4 rigid transforms of one frame. */
typedef struct occwm_pose {
  double cam_to_world[16];
  double grid_to_world[16];
} occwm_pose;

/* Optional outputs of predict (1 frame) / rollout (k frames, frame-major); a NULL pointer (with
 * size 0) is not written. Sizes are element counts and must be exactly k x per frame. */
typedef struct occwm_forecast {
  uint8_t* labels; /* voxel_count per frame, classes 0..num_classes-1 */
  size_t labels_size;
  float* class_probs; /* voxel_count x num_classes per frame, [voxel][class] */
  size_t class_probs_size;
  int32_t* tokens; /* token_count per frame */
  size_t tokens_size;
  float* token_logits; /* token_count x codebook_size per frame, [cell][code] */
  size_t token_logits_size;
} occwm_forecast;

typedef struct occwm_model_info {
  int32_t grid[3];       /* X, Y, Z voxels: labels are flat (x * Y + y) * Z + z */
  int32_t voxel_count;   /* X * Y * Z */
  int32_t token_grid[2]; /* 30 x 30 */
  int32_t token_count;
  int32_t codebook_size;
  int32_t num_classes;
  int32_t has_world_model;
  int32_t uses_pose;
  int32_t history_window; /* attention window W (0 without a world model) */
} occwm_model_info;

/* Version string of the library, and OCCWM_API_VERSION it was built with. */
const char* occwm_version(void);
int occwm_api_version(void);
const char* occwm_status_name(occwm_status status);
/* Message of the last failed call made by this thread ("" if none). Valid until this thread's
 * next failing call. */
const char* occwm_last_error(void);
/* 0 trace, 1 debug, 2 info, 3 warn, 4 error, 5 critical, 6 off (the C API's default). */
void occwm_set_log_level(int level);

occwm_status occwm_model_load(const char* path, occwm_model** out);
/* Flags of occwm_model_load_ex. 0 = occwm_model_load: the file is mapped (no copy) and must not
 * be truncated or rewritten in place while the model lives. OCCWM_LOAD_COPY reads it into
 * memory: afterwards the file may change or vanish. Unknown flags: OCCWM_INVALID_ARGUMENT. */
#define OCCWM_LOAD_COPY 1u
occwm_status occwm_model_load_ex(const char* path, uint32_t flags, occwm_model** out);
occwm_status occwm_model_load_from_memory(const void* data, size_t size, occwm_model** out);
void occwm_model_free(occwm_model* model); /* NULL is a no-op; sessions keep the model alive */
occwm_status occwm_model_get_info(const occwm_model* model, occwm_model_info* info);

/* What turns the model's output into voxel labels (occwm::HeadKind). */
typedef enum occwm_head_kind {
  OCCWM_HEAD_TOKENS = 0,   /* the paper's variants: forecast tokens, decoded by the tokenizer */
  OCCWM_HEAD_GEOMETRY = 1, /* roboocc-geo: a geometry head over the warped history */
  OCCWM_HEAD_ALIGNED = 2   /* roboocc-aligned: a voxel head over the history vote (no tokens) */
} occwm_head_kind;
occwm_status occwm_model_head_kind(const occwm_model* model, int32_t* kind);

void occwm_session_params_default(occwm_session_params* params);
occwm_status occwm_session_arena_size(const occwm_model* model, const occwm_session_params* params,
                                      size_t* bytes);
/* arena: at least occwm_session_arena_size bytes, 64-byte aligned, outliving the session; or
 * NULL (with size 0) to let the library allocate it. */
occwm_status occwm_session_create(const occwm_model* model, const occwm_session_params* params,
                                  void* arena, size_t arena_size, occwm_session** out);
void occwm_session_free(occwm_session* session); /* NULL is a no-op */

occwm_status occwm_session_observe(occwm_session* session, const uint8_t* labels, size_t count,
                                   const occwm_pose* pose);
occwm_status occwm_session_observe_tokens(occwm_session* session, const int32_t* tokens,
                                          size_t count, const occwm_pose* pose);
/* A forecast fed back as the next frame (as a rollout does): its tokens drive the world model,
 * its labels (voxel count, 0..11) are what a geometry head (variant roboocc-geo) warps next
 * (a head with a history of observed frames keeps that history: the labels are checked only);
 * without a geometry head the labels are not read (observe_tokens). An aligned model
 * (roboocc-aligned, no tokenizer) takes no tokens (NULL, 0) and keeps its history of observed
 * frames. */
occwm_status occwm_session_observe_forecast(occwm_session* session, const int32_t* tokens,
                                            size_t token_count, const uint8_t* labels,
                                            size_t label_count, const occwm_pose* pose);
occwm_status occwm_session_predict(occwm_session* session, const occwm_pose* next_pose,
                                   const occwm_forecast* out);
occwm_status occwm_session_rollout(occwm_session* session, const occwm_pose* future_poses, size_t k,
                                   const occwm_forecast* out);
/* The tokenizer alone (Session::encode / decode), stateless: a frame's labels (voxel_count,
 * 0..num_classes-1 or 255 unknown) -> its tokens (token_count), and tokens -> labels and, when
 * class_probs is not NULL, probabilities (voxel_count x num_classes, [voxel][class]). A model
 * without a tokenizer (OCCWM_HEAD_ALIGNED) refuses both with OCCWM_UNSUPPORTED. Step calls:
 * they allocate nothing and leave the session's stream as it was. */
occwm_status occwm_session_encode(occwm_session* session, const uint8_t* labels, size_t label_count,
                                  int32_t* tokens, size_t token_count);
occwm_status occwm_session_decode(occwm_session* session, const int32_t* tokens, size_t token_count,
                                  uint8_t* labels, size_t label_count, float* class_probs,
                                  size_t class_probs_size);
occwm_status occwm_session_reset(occwm_session* session);
occwm_status occwm_session_frames_observed(const occwm_session* session, int32_t* frames);
/* 1 when the session runs the world model (occwm_session_params.world_model resolved), else 0. */
occwm_status occwm_session_runs_world_model(const occwm_session* session, int32_t* runs);
/* What the latest observe / observe_tokens did (occwm_observe_outcome), and the faults met since
 * the session was created. */
occwm_status occwm_session_last_observe(const occwm_session* session, int32_t* outcome);
occwm_status occwm_session_faults(const occwm_session* session, occwm_faults* faults);
/* Session snapshots (occwm/snapshot.h, docs/snapshot-format.md): the committed streaming state
 * as a .occsnap file, so that a restarted process forecasts on where it stopped. Not step
 * calls: they allocate. save writes atomically (temporary file + rename). restore refuses
 * another model, another world-model setting, another format major or a damaged file with
 * OCCWM_FORMAT_ERROR (the message names the problem) and then leaves the session unchanged; a
 * restored session forecasts bit for bit what the saved one would have. In memory: *size gets
 * the snapshot's byte count; with data NULL (or capacity too small: OCCWM_OUT_OF_RANGE) nothing
 * is written. */
occwm_status occwm_session_save_snapshot(occwm_session* session, const char* path);
occwm_status occwm_session_restore_snapshot(occwm_session* session, const char* path);
occwm_status occwm_session_save_snapshot_to_memory(occwm_session* session, void* data,
                                                   size_t capacity, size_t* size);
occwm_status occwm_session_restore_snapshot_from_memory(occwm_session* session, const void* data,
                                                        size_t size);
/* Message of the session's last failed call ("" if none). */
const char* occwm_session_last_error(const occwm_session* session);

#ifdef __cplusplus
}
#endif

#endif /* OCCWM_OCCWM_H_ */
