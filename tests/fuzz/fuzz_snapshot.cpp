// libFuzzer target: the session snapshot parser (Session::restore_snapshot, snapshot.h).
//
// Each input is tried twice: as it is (the trailer's checksum then refuses almost every
// mutation) and re-signed (its last 8 bytes replaced by the checksum of the bytes before the
// trailer), so that mutations reach the FlatBuffers verifier and the semantic checks behind it.
// Checked for every attempt:
// - nothing crashes, hangs or trips ASan/UBSan; a refusal is a FormatError with a message;
// - a refused snapshot changes nothing: the session forecasts exactly as its twin, which was
//   never offered it;
// - an accepted one leaves a session that forecasts (a Status, ok or not) and saves again.
// The model: the file named by OCCWM_FUZZ_SESSION_MODEL (scripts/fuzz.sh: the tiny 4x4x2
// geometry-head model). OCCWM_FUZZ_SNAPSHOT_SEED=path writes a valid snapshot of the fuzzed
// session there at start-up (the corpus seed).
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <vector>

#include "occwm/error.h"
#include "occwm/file_io.h"
#include "occwm/model.h"
#include "occwm/model_file.h"
#include "occwm/session.h"

namespace {

using occwm::FramePose;
using occwm::Session;

std::shared_ptr<const occwm::Model> g_model;
std::unique_ptr<Session> g_session, g_twin;
std::vector<std::uint8_t> g_good;  // the twin's snapshot: puts g_session back after a success

void die(const char* what) {
  std::fprintf(stderr, "fuzz_snapshot: %s\n", what);
  std::abort();
}

FramePose pose(int t) {
  FramePose p;
  const double c = std::cos(0.05 * t), s = std::sin(0.05 * t), x = 0.04 * t;
  p.grid_to_world = {c, -s, 0, x, s, c, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  p.cam_to_world = {0, 0, 1, x, -1, 0, 0, 0, 0, -1, 0, 1.2, 0, 0, 0, 1};
  return p;
}

std::vector<std::uint8_t> forecast(Session& s) {
  std::vector<std::uint8_t> labels(static_cast<std::size_t>(g_model->voxel_count()));
  const occwm::Status st = s.predict(pose(9), {labels, {}, {}, {}});
  if (!st.is_ok() && st.message()[0] == '\0') die("a failed predict without a message");
  if (!st.is_ok()) labels.assign(1, 0xEE);
  return labels;
}

void attempt(const std::uint8_t* data, std::size_t size) {
  bool accepted = false;
  try {
    g_session->restore_snapshot(std::span<const std::uint8_t>(data, size));
    accepted = true;
  } catch (const occwm::FormatError& e) {
    if (e.what()[0] == '\0') die("a refusal without a message");
  }
  if (!accepted) {
    if (g_session->frames_observed() != g_twin->frames_observed() ||
        g_session->world_steps() != g_twin->world_steps() ||
        forecast(*g_session) != forecast(*g_twin)) {
      die("a refused snapshot changed the session");
    }
    return;
  }
  forecast(*g_session);
  (void)g_session->save_snapshot();
  g_session->restore_snapshot(g_good);
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  const char* path = std::getenv("OCCWM_FUZZ_SESSION_MODEL");
  if (path == nullptr) die("set OCCWM_FUZZ_SESSION_MODEL to a (tiny) .occwm model");
  g_model = occwm::Model::load(path);
  g_session = std::make_unique<Session>(g_model);
  g_twin = std::make_unique<Session>(g_model);
  const auto v = static_cast<std::size_t>(g_model->voxel_count());
  std::vector<std::uint8_t> labels(v);
  for (int t = 0; t < 5; ++t) {
    for (std::size_t i = 0; i < v; ++i)
      labels[i] = static_cast<std::uint8_t>((i * 7 + static_cast<std::size_t>(t)) % 13 == 12
                                                ? 255
                                                : (i + static_cast<std::size_t>(t)) % 12);
    if (!g_session->observe(labels, pose(t)) || !g_twin->observe(labels, pose(t)))
      die("the start-up stream was refused");
  }
  g_good = g_twin->save_snapshot();
  if (const char* seed = std::getenv("OCCWM_FUZZ_SNAPSHOT_SEED")) {
    occwm::write_file_atomic(seed, g_good);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  attempt(data, size);
  if (size >= 16) {
    std::vector<std::uint8_t> signed_input(data, data + size);
    const std::uint64_t sum =
        occwm::model_checksum(std::span<const std::uint8_t>(signed_input).first(size - 16));
    std::memcpy(signed_input.data() + size - 8, &sum, sizeof sum);
    attempt(signed_input.data(), size);
  }
  return 0;
}
