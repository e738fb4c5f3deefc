// A session's committed streaming state as one unit: read out for a snapshot, checked and put
// back on restore (session_state.h CommittedState; the file: format/snapshot/file.cpp).
#include <cmath>
#include <cstring>
#include <limits>

#include "engine/pose.h"
#include "engine/session_state.h"

namespace occwm::engine {

CommittedState SessionState::committed_state() const noexcept {
  CommittedState c;
  c.arena = {arena_ + b_.state_begin, b_.state_end - b_.state_begin};
  if (world_ && p_->has_tok)
    c.pending_tokens = {b_.pending_tokens, static_cast<std::size_t>(cells_)};
  c.frames = frames_;
  c.committed = committed_;
  c.pending_pose = pending_pose_;
  c.hist_count = hist_count_;
  c.hist_newest = hist_newest_;
  return c;
}

Status SessionState::restore_committed(const CommittedState& c) noexcept {
  using SC = StatusCode;
  const std::size_t region = b_.state_end - b_.state_begin;
  if (c.arena.size() != region) {
    return Status::error(SC::kInvalidArgument,
                         "state: %zu bytes, this session's committed state has %zu", c.arena.size(),
                         region);
  }
  const bool tokens = world_ && p_->has_tok;
  if (c.pending_tokens.size() != (tokens ? static_cast<std::size_t>(cells_) : 0)) {
    return Status::error(SC::kInvalidArgument, "state: %zu pending tokens, expected %d",
                         c.pending_tokens.size(), tokens ? cells_ : 0);
  }
  // The state machine: a session with the world model commits every frame but the pending one.
  if (c.frames < 0 || c.committed < 0) {
    return Status::error(SC::kInvalidArgument, "state: negative counters (%d frames, %ld steps)",
                         c.frames, c.committed);
  }
  const long want = world_ && c.frames > 0 ? static_cast<long>(c.frames) - 1 : 0;
  const bool saturated = c.frames == std::numeric_limits<int>::max() && c.committed >= want;
  if (c.committed != want && !saturated) {
    return Status::error(SC::kInvalidArgument,
                         "state: %ld committed world steps after %d frames (expected %ld)",
                         c.committed, c.frames, want);
  }
  if (c.frames > 0) {
    if (Status s = check_pose(c.pending_pose, "state: pending pose"); !s) return s;
  }
  // The history ring fills slots 0, 1, ... and then wraps.
  const int h = history_len();
  const bool ring_ok =
      h == 0 ? c.hist_count == 0 && c.hist_newest == 0
             : c.hist_count >= 0 && c.hist_count <= h && c.hist_newest >= 0 && c.hist_newest < h &&
                   (c.hist_count == h || c.hist_newest == std::max(c.hist_count - 1, 0));
  if (!ring_ok || c.hist_count > c.frames) {
    return Status::error(SC::kInvalidArgument,
                         "state: history ring of %d slots cannot hold %d frames with the newest in "
                         "slot %d after %d observed",
                         h, c.hist_count, c.hist_newest, c.frames);
  }
  for (std::size_t i = 0; i < c.pending_tokens.size(); ++i) {
    if (c.pending_tokens[i] < 0 || c.pending_tokens[i] >= p_->tok.codes) {
      return Status::error(SC::kInvalidArgument, "state: pending token %zu is %d (expected 0..%d)",
                           i, c.pending_tokens[i], p_->tok.codes - 1);
    }
  }
  // The regions of the committed state: float rings, then the history's labels and poses.
  const std::byte* base = c.arena.data();
  const std::size_t labels_at =
      b_.hist_labels ? static_cast<std::size_t>(reinterpret_cast<std::byte*>(b_.hist_labels) -
                                                (arena_ + b_.state_begin))
                     : region;
  for (std::size_t at = 0; at + sizeof(float) <= labels_at; at += sizeof(float)) {
    float v;
    std::memcpy(&v, base + at, sizeof v);
    if (!std::isfinite(v))
      return Status::error(SC::kInvalidArgument, "state: a non-finite value at byte %zu", at);
  }
  if (b_.hist_labels) {
    const std::size_t poses_at = static_cast<std::size_t>(
        reinterpret_cast<std::byte*>(b_.hist_pose) - (arena_ + b_.state_begin));
    const std::size_t v = static_cast<std::size_t>(voxels_);
    for (int slot = 0; slot < c.hist_count; ++slot) {
      const auto* l = reinterpret_cast<const std::uint8_t*>(base + labels_at) + slot * v;
      for (std::size_t i = 0; i < v; ++i) {
        if (l[i] >= p_->tok.classes && l[i] != p_->tok.unknown_label) {
          return Status::error(SC::kInvalidArgument,
                               "state: history frame %d, voxel %zu is %d (expected 0..%d or %d)",
                               slot, i, l[i], p_->tok.classes - 1, p_->tok.unknown_label);
        }
      }
      FramePose pose;
      std::memcpy(&pose, base + poses_at + slot * sizeof(FramePose), sizeof pose);
      if (Status s = check_pose(pose, "state: history pose"); !s) return s;
    }
  }
  std::memcpy(arena_ + b_.state_begin, c.arena.data(), region);
  if (tokens)
    std::memcpy(b_.pending_tokens, c.pending_tokens.data(), c.pending_tokens.size_bytes());
  frames_ = c.frames;
  committed_ = c.committed;
  pending_pose_ = c.pending_pose;
  hist_count_ = c.hist_count;
  hist_newest_ = c.hist_newest;
  head_valid_ = false;
  return Status::ok();
}

}  // namespace occwm::engine
