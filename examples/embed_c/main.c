/* occwm embedded the way robot firmware would: everything is set up once, then a fixed-rate
 * loop observes each frame and forecasts the next one with no heap allocation, reporting its
 * worst-case step time.
 *
 *   occwm_embed MODEL.occwm SEQUENCE.occseq [RATE_HZ] [THREADS]
 *
 * Start-up (allowed to allocate): load the model, open the sequence (the stand-in for the
 * sensor stream), query the arena size and check it fits the static arena below, create the
 * session in it, run one warm-up step and reset.
 * Loop (must not allocate): for frame t, observe(frame t); predict(pose of frame t+1) into a
 * static output buffer; score the forecast against frame t+1 (the fraction of known voxels
 * whose class is right); sleep to the next tick of the fixed rate. With glibc the heap in use
 * is measured before and after the loop (mallinfo2) to show that it did not grow.
 * Exit status: 0 on success, 1 on any error (the message says which call failed and why).
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include "occwm/occwm.h"
#include "occwm/occwm_sequence.h"

/* The session arena: statically allocated, 64-byte aligned. Sized for the `paper` preset with
 * room to spare (docs/runtime.md lists the arena of each preset). */
#ifndef EMBED_ARENA_BYTES
#define EMBED_ARENA_BYTES (192u * 1024u * 1024u)
#endif
static _Alignas(64) unsigned char g_arena[EMBED_ARENA_BYTES];

#define MAX_VOXELS (60 * 60 * 36)
static uint8_t g_forecast[MAX_VOXELS];

static double now_ms(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static void sleep_until_ms(double deadline) {
  struct timespec ts;
  double ms = deadline;
  ts.tv_sec = (time_t)(ms / 1e3);
  ts.tv_nsec = (long)((ms - (double)ts.tv_sec * 1e3) * 1e6);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR) {
  }
}

static size_t heap_in_use(void) {
#if defined(__GLIBC__)
  struct mallinfo2 mi = mallinfo2();
  return mi.uordblks + mi.hblkhd;
#else
  return 0;
#endif
}

static int fail(const char* what, occwm_status st, const char* msg) {
  fprintf(stderr, "occwm_embed: %s failed: %s: %s\n", what, occwm_status_name(st), msg);
  return 1;
}

int main(int argc, char** argv) {
  if (argc < 3) {
    fprintf(stderr, "usage: %s MODEL.occwm SEQUENCE.occseq [RATE_HZ] [THREADS]\n", argv[0]);
    return 1;
  }
  const double rate_hz = argc > 3 ? atof(argv[3]) : 2.0;
  const int threads = argc > 4 ? atoi(argv[4]) : 1;
  if (rate_hz <= 0.0 || threads < 1) {
    fprintf(stderr, "occwm_embed: RATE_HZ must be > 0 and THREADS >= 1\n");
    return 1;
  }

  /* ---- start-up ---- */
  occwm_model* model = NULL;
  occwm_status st = occwm_model_load(argv[1], &model);
  if (st != OCCWM_OK) return fail("occwm_model_load", st, occwm_last_error());
  occwm_model_info info;
  occwm_model_get_info(model, &info);
  if (!info.has_world_model || info.voxel_count > MAX_VOXELS) {
    fprintf(stderr, "occwm_embed: %s: no world model or grid larger than 60x60x36\n", argv[1]);
    occwm_model_free(model);
    return 1;
  }
  char err[256];
  occwm_sequence* seq = NULL;
  st = occwm_sequence_open(argv[2], &seq, err, sizeof err);
  if (st != OCCWM_OK) {
    occwm_model_free(model);
    return fail("occwm_sequence_open", st, err);
  }
  if (occwm_sequence_voxel_count(seq) != (size_t)info.voxel_count ||
      occwm_sequence_frame_count(seq) < 2) {
    fprintf(stderr, "occwm_embed: %s: grid differs from the model's or fewer than 2 frames\n",
            argv[2]);
    occwm_sequence_free(seq);
    occwm_model_free(model);
    return 1;
  }

  occwm_session_params params;
  occwm_session_params_default(&params);
  params.threads = threads;
  params.max_rollout = 1;
  size_t need = 0;
  st = occwm_session_arena_size(model, &params, &need);
  if (st != OCCWM_OK) return fail("occwm_session_arena_size", st, occwm_last_error());
  if (need > sizeof g_arena) {
    fprintf(stderr, "occwm_embed: the session needs %zu arena bytes, the static arena has %zu\n",
            need, sizeof g_arena);
    return 1;
  }
  occwm_session* session = NULL;
  st = occwm_session_create(model, &params, g_arena, sizeof g_arena, &session);
  if (st != OCCWM_OK) return fail("occwm_session_create", st, occwm_last_error());
  /* params.world_model is OCCWM_WORLD_MODEL_AUTO: the model decides whether it runs. */
  int32_t world = 0;
  occwm_session_runs_world_model(session, &world);
  printf(
      "model %s: %dx%dx%d grid, history window %d; arena %zu of %zu static bytes; %d thread(s); "
      "world model %s\n",
      argv[1], info.grid[0], info.grid[1], info.grid[2], info.history_window, need, sizeof g_arena,
      threads, world ? "on" : "off (not needed by this model)");

  /* Warm-up step, still start-up: the first parallel region starts the OpenMP thread pool. */
  {
    const uint8_t* labels;
    occwm_pose pose;
    occwm_forecast out;
    memset(&out, 0, sizeof out);
    out.labels = g_forecast;
    out.labels_size = (size_t)info.voxel_count;
    occwm_sequence_frame(seq, 0, &labels, &pose);
    st = occwm_session_observe(session, labels, (size_t)info.voxel_count, &pose);
    if (st == OCCWM_OK) st = occwm_session_predict(session, &pose, &out);
    if (st != OCCWM_OK) return fail("warm-up step", st, occwm_session_last_error(session));
    occwm_session_reset(session);
  }

  /* ---- fixed-rate loop: no heap from here on ---- */
  const int frames = occwm_sequence_frame_count(seq);
  const double period_ms = 1e3 / rate_hz;
  const size_t heap_before = heap_in_use();
  double worst_ms = 0.0, total_ms = 0.0, correct_sum = 0.0;
  int steps = 0, overruns = 0;
  double tick = now_ms();
  for (int t = 0; t + 1 < frames; ++t) {
    const uint8_t* labels;
    const uint8_t* next_labels;
    occwm_pose pose, next_pose;
    occwm_sequence_frame(seq, t, &labels, &pose);
    occwm_sequence_frame(seq, t + 1, &next_labels, &next_pose);

    const double t0 = now_ms();
    st = occwm_session_observe(session, labels, (size_t)info.voxel_count, &pose);
    if (st != OCCWM_OK) return fail("occwm_session_observe", st, occwm_session_last_error(session));
    occwm_forecast out;
    memset(&out, 0, sizeof out);
    out.labels = g_forecast;
    out.labels_size = (size_t)info.voxel_count;
    st = occwm_session_predict(session, &next_pose, &out);
    if (st != OCCWM_OK) return fail("occwm_session_predict", st, occwm_session_last_error(session));
    const double step_ms = now_ms() - t0;

    size_t known = 0, right = 0;
    for (int v = 0; v < info.voxel_count; ++v) {
      if (next_labels[v] == 255) continue;
      ++known;
      right += g_forecast[v] == next_labels[v];
    }
    correct_sum += known ? (double)right / (double)known : 0.0;
    if (step_ms > worst_ms) worst_ms = step_ms;
    total_ms += step_ms;
    ++steps;
    tick += period_ms;
    if (now_ms() > tick) {
      ++overruns; /* the step missed its deadline: restart the schedule from now */
      tick = now_ms();
    } else {
      sleep_until_ms(tick);
    }
  }
  const size_t heap_after = heap_in_use();

  printf("%d steps at %.1f Hz: mean %.1f ms, worst %.1f ms per observe+predict, %d overrun(s)\n",
         steps, rate_hz, total_ms / steps, worst_ms, overruns);
  printf("voxel accuracy of the forecasts (known voxels): %.2f %%\n", 100.0 * correct_sum / steps);
#if defined(__GLIBC__)
  printf("heap in use before / after the loop: %zu / %zu bytes\n", heap_before, heap_after);
#endif
  occwm_session_free(session);
  occwm_sequence_free(seq);
  occwm_model_free(model);
  if (heap_after > heap_before) {
    fprintf(stderr, "occwm_embed: the heap grew by %zu bytes during the loop\n",
            heap_after - heap_before);
    return 1;
  }
  return 0;
}
