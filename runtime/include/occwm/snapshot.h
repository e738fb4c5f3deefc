// Session snapshots (.occsnap, schema/occsnap.fbs, docs/snapshot-format.md): a session's
// committed streaming state (the world model's conv rings and K/V caches, the history of
// observed frames, the step counters) in a small versioned file, so that a restarted process
// forecasts on from where it stopped instead of refilling 16 frames of history.
//
// Session::save_snapshot / restore_snapshot (session.h) write and read them. A restored session
// forecasts bit for bit what the uninterrupted one does (same model, precision and ISA). Refused,
// with a FormatError that names the problem, and leaving the session unchanged: another model
// (name, checksum or sizes), a session with the world model on where the snapshot had it off or
// the reverse, a newer format major or another state layout, a damaged or truncated file (the
// trailer's checksum, the FlatBuffers verifier, then every value checked against the session).
#pragma once

#include <cstdint>
#include <span>
#include <string>

namespace occwm {

inline constexpr std::uint16_t kSnapshotFormatMajor = 1;
inline constexpr std::uint16_t kSnapshotFormatMinor = 0;
inline constexpr const char* kSnapshotFileExtension = ".occsnap";

// What a snapshot says about itself (for `occwm inspect` and tests); checksum and structure
// verified, not its fit to any session.
struct SnapshotInfo {
  std::uint16_t format_major = 0, format_minor = 0;
  std::string writer;
  std::string model_name;
  std::uint64_t model_checksum = 0;
  bool world_model = false;
  std::string precision, isa;
  int frames_observed = 0;
  long world_steps = 0;
  int history_frames = 0;
  std::uint64_t state_bytes = 0;  // uncompressed
  std::uint64_t file_bytes = 0;
};

// Throws FormatError (prefixed by `name`) for a damaged or unsupported file.
SnapshotInfo read_snapshot_info(std::span<const std::uint8_t> bytes,
                                const std::string& name = "snapshot");

}  // namespace occwm
