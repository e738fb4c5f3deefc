// The session snapshot file (.occsnap, schema/occsnap.fbs, snapshot.h): writing a session's
// committed state, reading one back after every check.
#include <cstring>
#include <string>
#include <vector>

#include "engine/session_state.h"
#include "format/zstd_codec.h"
#include "occsnap_generated.h"
#include "occwm/error.h"
#include "occwm/file_io.h"
#include "occwm/model_file.h"
#include "occwm/snapshot.h"

namespace occwm {
namespace {

constexpr char kTrailerMagic[8] = {'O', 'C', 'S', 'N', 'S', 'U', 'M', '1'};
constexpr std::size_t kTrailerSize = 16;
constexpr int kZstdLevel = 1;  // the rings are floats: higher levels gain < 1 % and cost 2x
// Far above any state the runtime plans (a few MiB), so that a crafted size is refused before
// anything is allocated for it.
constexpr std::uint64_t kMaxStateBytes = std::uint64_t{1} << 32;

[[noreturn]] void fail(const std::string& name, const std::string& what) {
  throw FormatError(name + ": " + what);
}

snap::Pose to_fbs(const FramePose& p) {
  return snap::Pose(flatbuffers::span<const double, 16>(p.cam_to_world),
                    flatbuffers::span<const double, 16>(p.grid_to_world));
}

FramePose from_fbs(const snap::Pose& p) {
  FramePose out;
  for (int i = 0; i < 16; ++i) {
    out.cam_to_world[i] = p.cam_to_world()->Get(i);
    out.grid_to_world[i] = p.grid_to_world()->Get(i);
  }
  return out;
}

// The verified root of a snapshot file (trailer, identifier, FlatBuffers verifier, version).
const snap::Snapshot* open_snapshot(std::span<const std::uint8_t> file, const std::string& name) {
  if (file.size() < kTrailerSize + 8) {
    fail(name, "truncated: " + std::to_string(file.size()) +
                   " bytes is too short for a session snapshot");
  }
  const std::span<const std::uint8_t> body = file.first(file.size() - kTrailerSize);
  const std::uint8_t* trailer = file.data() + body.size();
  if (std::memcmp(trailer, kTrailerMagic, sizeof kTrailerMagic) != 0) {
    if (file.size() >= 8 && snap::SnapshotBufferHasIdentifier(file.data()))
      fail(name, "no checksum trailer: the file is truncated or damaged");
    fail(name, "not an occwm session snapshot (no \"OCSNSUM1\" trailer)");
  }
  std::uint64_t stored;
  std::memcpy(&stored, trailer + 8, sizeof stored);
  verify_checksum(name, body, stored);
  if (!snap::SnapshotBufferHasIdentifier(body.data()))
    fail(name, "not an occwm session snapshot (file identifier is not \"OCSN\")");
  flatbuffers::Verifier verifier(body.data(), body.size());
  if (!snap::VerifySnapshotBuffer(verifier))
    fail(name, "corrupt session snapshot (FlatBuffers verification failed)");
  const snap::Snapshot* root = snap::GetSnapshot(body.data());
  if (root->version_major() == 0) fail(name, "missing format version");
  if (root->version_major() > kSnapshotFormatMajor) {
    fail(name, "snapshot format " + std::to_string(root->version_major()) + "." +
                   std::to_string(root->version_minor()) + " is newer than this reader (" +
                   std::to_string(kSnapshotFormatMajor) + "." +
                   std::to_string(kSnapshotFormatMinor) + "); upgrade occwm");
  }
  if (root->pending_pose() == nullptr) fail(name, "no pending pose");
  return root;
}

std::string str(const flatbuffers::String* s) { return s ? s->str() : std::string(); }

}  // namespace

SnapshotInfo read_snapshot_info(std::span<const std::uint8_t> bytes, const std::string& name) {
  const snap::Snapshot* r = open_snapshot(bytes, name);
  SnapshotInfo i;
  i.format_major = r->version_major();
  i.format_minor = r->version_minor();
  i.writer = str(r->writer());
  i.model_name = str(r->model_name());
  i.model_checksum = r->model_checksum();
  i.world_model = r->world_model();
  i.precision = str(r->precision());
  i.isa = str(r->isa());
  i.frames_observed = r->frames_observed();
  i.world_steps = static_cast<long>(r->world_steps());
  i.history_frames = r->history_count();
  i.state_bytes = r->state_size();
  i.file_bytes = bytes.size();
  return i;
}

std::vector<std::uint8_t> Session::save_snapshot() const {
  const engine::CommittedState c = s_->committed_state();
  const Model& m = s_->model();
  const std::vector<std::uint8_t> packed = detail::zstd_compress(
      {reinterpret_cast<const std::uint8_t*>(c.arena.data()), c.arena.size()}, kZstdLevel);
  flatbuffers::FlatBufferBuilder fb(packed.size() + 4096);
  const auto writer = fb.CreateString(std::string("occwm ") + OCCWM_VERSION_STRING);
  const auto model_name = fb.CreateString(m.info().name);
  const auto precision = fb.CreateString(precision_name(s_->precision()));
  const auto isa = fb.CreateString(kernel_isa_name(s_->isa()));
  const auto state = fb.CreateVector(packed);
  const auto tokens = fb.CreateVector(c.pending_tokens.data(), c.pending_tokens.size());
  const snap::Pose pose = to_fbs(c.pending_pose);
  snap::SnapshotBuilder b(fb);
  b.add_version_major(kSnapshotFormatMajor);
  b.add_version_minor(kSnapshotFormatMinor);
  b.add_writer(writer);
  b.add_model_name(model_name);
  b.add_model_checksum(m.info().checksum);
  b.add_voxel_count(m.voxel_count());
  b.add_token_count(m.token_count());
  b.add_world_model(s_->runs_world_model());
  b.add_precision(precision);
  b.add_isa(isa);
  b.add_frames_observed(c.frames);
  b.add_world_steps(c.committed);
  b.add_pending_pose(&pose);
  b.add_history_count(c.hist_count);
  b.add_history_newest(c.hist_newest);
  b.add_state_layout(engine::kCommittedStateLayout);
  b.add_state_size(c.arena.size());
  b.add_state_zstd(state);
  b.add_pending_tokens(tokens);
  snap::FinishSnapshotBuffer(fb, b.Finish());
  std::vector<std::uint8_t> out(fb.GetBufferPointer(), fb.GetBufferPointer() + fb.GetSize());
  const std::uint64_t sum = model_checksum(out);
  out.insert(out.end(), kTrailerMagic, kTrailerMagic + sizeof kTrailerMagic);
  const auto* s = reinterpret_cast<const std::uint8_t*>(&sum);
  out.insert(out.end(), s, s + sizeof sum);
  return out;
}

void Session::save_snapshot(const std::filesystem::path& path) const {
  write_file_atomic(path, save_snapshot());
}

void Session::restore_snapshot(std::span<const std::uint8_t> bytes) {
  const std::string name = "snapshot";
  const snap::Snapshot* r = open_snapshot(bytes, name);
  const Model& m = s_->model();
  const std::string model_name = str(r->model_name());
  if (model_name != m.info().name || r->model_checksum() != m.info().checksum ||
      r->voxel_count() != m.voxel_count() || r->token_count() != m.token_count()) {
    char msg[512];
    std::snprintf(msg, sizeof msg,
                  "taken with model '%s' (checksum %016llx, %d voxels, %d tokens); this session "
                  "runs '%s' (checksum %016llx, %d voxels, %d tokens)",
                  model_name.c_str(), static_cast<unsigned long long>(r->model_checksum()),
                  r->voxel_count(), r->token_count(), m.info().name.c_str(),
                  static_cast<unsigned long long>(m.info().checksum), m.voxel_count(),
                  m.token_count());
    fail(name, msg);
  }
  if (r->world_model() != s_->runs_world_model()) {
    fail(name, std::string("taken by a session with the world model ") +
                   (r->world_model() ? "on" : "off") + "; this session runs it " +
                   (s_->runs_world_model() ? "on" : "off") + " (SessionParams::world_model)");
  }
  if (r->state_layout() != engine::kCommittedStateLayout) {
    fail(name, "state layout " + std::to_string(r->state_layout()) + " (this runtime's is " +
                   std::to_string(engine::kCommittedStateLayout) +
                   "): written by another occwm version");
  }
  const engine::CommittedState mine = s_->committed_state();
  if (r->state_size() != mine.arena.size()) {
    fail(name, "state of " + std::to_string(r->state_size()) + " bytes; this session's is " +
                   std::to_string(mine.arena.size()));
  }
  if (r->state_size() > kMaxStateBytes || r->state_zstd() == nullptr)
    fail(name, "no state (or an impossible size)");
  const std::vector<std::uint8_t> raw = detail::zstd_decompress(
      {r->state_zstd()->data(), r->state_zstd()->size()}, r->state_size(), name + ": state");
  std::vector<std::int32_t> tokens;
  if (r->pending_tokens()) tokens.assign(r->pending_tokens()->begin(), r->pending_tokens()->end());
  engine::CommittedState c;
  c.arena = {reinterpret_cast<const std::byte*>(raw.data()), raw.size()};
  c.pending_tokens = tokens;
  c.frames = r->frames_observed();
  c.committed = static_cast<long>(r->world_steps());
  c.pending_pose = from_fbs(*r->pending_pose());
  c.hist_count = r->history_count();
  c.hist_newest = r->history_newest();
  if (Status s = s_->restore_committed(c); !s) fail(name, s.message());
}

void Session::restore_snapshot(const std::filesystem::path& path) {
  const std::vector<std::uint8_t> bytes = read_file_bytes(path);
  try {
    restore_snapshot(std::span<const std::uint8_t>(bytes));
  } catch (const FormatError& e) {
    // Name the file instead of "snapshot".
    const std::string what = e.what();
    const std::string prefix = "snapshot: ";
    throw FormatError(path.string() + ": " +
                      (what.rfind(prefix, 0) == 0 ? what.substr(prefix.size()) : what));
  }
}

}  // namespace occwm
