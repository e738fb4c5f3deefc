// A session's buffers, all carved out of one arena (plan.cpp), and the ring buffers that hold
// the world model's temporal state.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "engine/prepared.h"
#include "kernels/types.h"
#include "occwm/session_params.h"

namespace occwm::engine {

using kernels::FeatureMap;

// The per-frame inputs a layer remembers (a causal conv's inputs, an attention's K or V).
//
// Frame numbers count world steps since reset; n = the committed steps. Frames <= n live in the
// main ring of cap = hist + 1 slots (hist = the past frames any later step reads: k_t - 1 for a
// causal conv, W - 1 for attention): the committed frames n - hist .. n - 1 plus the "head" slot
// of frame n, which a committing step and a speculative first step both write, so the committed
// history is never touched by speculation. Rollout frames > n go to a separate scratch ring
// (scap slots), so a rollout never overwrites what the next observe needs. Slots of frames
// before 0 are zero after reset (the causal zero padding). With hist = 0 nothing is ever read
// back and one slot serves every frame.
struct Ring {
  float* main = nullptr;
  float* scratch = nullptr;
  int cap = 1, scap = 0, hist = 0;
  long slot = 0;    // floats per slot (a padded map)
  FeatureMap geom;  // geometry of every slot (data unset)

  [[nodiscard]] float* slot_data(long f, long n) const {
    if (hist == 0) return main;
    if (f <= n) return main + (((f % cap) + cap) % cap) * slot;
    return scratch + ((f - n - 1) % scap) * slot;
  }
  [[nodiscard]] FeatureMap frame(long f, long n) const {
    FeatureMap m = geom;
    m.data = slot_data(f, n);
    return m;
  }
};

struct LayerState {
  Ring l1, l2, s1, s2;  // inputs of long.conv1, long.conv2, short.conv1, short.conv2
  Ring k, v;            // attention keys / values
};

struct WorldBufs {
  std::vector<LayerState> enc, dec;
  float *x0 = nullptr, *x1 = nullptr, *cat = nullptr, *q = nullptr, *ctx = nullptr;
  float *tmp = nullptr, *o1 = nullptr, *hid = nullptr, *mid_pad = nullptr, *mid_t = nullptr;
  float* logits = nullptr;
  float* cond = nullptr;      // per layer (encoder then decoder) 8 C: a1 b1 g1 a2 b2 g2, 1+b1, 1+b2
  float* pose_tmp = nullptr;  // 2 * max pose hidden
  double* gn = nullptr;       // GroupNorm partial sums
};

struct TokBufs {
  // encoder
  std::uint16_t* runs = nullptr;    // label_conv scratch: [pixels][Z][2]
  std::uint16_t* counts = nullptr;  // [pixels]
  FeatureMap fx, fh, ft, hx, hh, ht;
  float* ze = nullptr;    // [cells][code_dim]
  float* dist = nullptr;  // [cells][codes]
  // decoder
  FeatureMap zq, dhx, dhh, dht, dfx, dfh, dft;
  float* out = nullptr;  // [voxel cells][Z * D']
  double* gn = nullptr;
};

// The roboocc-geo head: activations (one member of the scratch union) and its frames.
struct GeoBufs {
  std::uint8_t* code = nullptr;                      // [voxels] warp codes
  float *h0 = nullptr, *h1 = nullptr, *u = nullptr;  // [voxels][C]; u also holds the logits
  float* prior = nullptr;  // [voxels][classes] the history head's soft prior (history_path)
};

// The roboocc-aligned model's step buffers, outside the activation union (the prior and class
// mass outlive the world step that runs between aligned_inputs and aligned_finish).
struct AlignedBufs {
  float* features = nullptr;  // [cells][2 (K + 2) Z]
  float* prior = nullptr;     // [voxels][K]
  float* known = nullptr;     // [voxels] the vote's class mass
  float* decoded = nullptr;   // [cells][pool^2 Z K]
  float* logits = nullptr;    // [voxels][K] (class probabilities asked for)
  // with voxel-context blocks (the fusion MLP as GEMMs): its output [voxels][K], input rows
  // [voxels][2 K (+ 1)], hidden volumes and the blocks' scratch [voxels][H]
  float *xin = nullptr, *h0 = nullptr, *h1 = nullptr, *u = nullptr, *fout = nullptr;
};

struct Buffers {
  TokBufs tok;
  WorldBufs world;
  GeoBufs geo;
  AlignedBufs aligned;
  // committed state: the last `history` observed frames' labels ([history][voxels], a ring) and
  // poses, for the geometry head or the aligned model; SessionState knows which slots hold
  // frames
  std::uint8_t* hist_labels = nullptr;
  FramePose* hist_pose = nullptr;
  std::uint8_t* geo_prev = nullptr;        // a rollout's previous forecast (the next warp source)
  std::uint8_t* geo_tok = nullptr;         // the token model's decoded forecast (token_input only)
  std::int32_t* pending_tokens = nullptr;  // the latest observed frame's tokens
  std::int32_t* feed_tokens = nullptr;     // a rollout's fed-back tokens
  // byte ranges of the arena, for reset() and the memory report
  std::size_t state_begin = 0, state_end = 0;      // main rings (committed temporal state)
  std::size_t rollout_begin = 0, rollout_end = 0;  // scratch rings
  std::size_t scratch_begin = 0, scratch_end = 0;  // activations (one union of the stages)
  std::size_t encode_bytes = 0, decode_bytes = 0, world_bytes = 0, geo_bytes = 0;
  // bf16 sessions: the conv inputs rounded to bf16 once per conv (Exec::bf16_scratch), sized
  // for the largest conv input (its kt frames)
  std::uint16_t* bf16_inputs = nullptr;
  long bf16_inputs_len = 0;
};

// Lays out every buffer in an arena starting at `base` (nullptr: only measure). max_rollout as
// in SessionParams. Returns the arena bytes.
// world: plan the world model's state and scratch (p.has_world and SessionParams::world_model);
// bf16: a bf16 session (plans Buffers::bf16_inputs).
std::size_t plan_buffers(std::byte* base, const Prepared& p, int max_rollout, bool world, bool bf16,
                         Buffers* out);

}  // namespace occwm::engine
