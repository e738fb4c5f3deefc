// The arena plan: [ committed state | rollout scratch state | tokens, geo frames | activation
// union ]. The tokenizer encoder, decoder, the world step and the geometry head never run at the
// same time, so their activations share one region sized for the largest.
#include <algorithm>

#include "engine/state.h"

namespace occwm::engine {
namespace {

constexpr std::size_t kAlign = 64;

class Bump {
 public:
  explicit Bump(std::byte* base) : base_(base) {}

  template <class T>
  T* take(std::size_t count) {
    off_ = (off_ + kAlign - 1) / kAlign * kAlign;
    T* p = base_ ? reinterpret_cast<T*>(base_ + off_) : nullptr;
    off_ += count * sizeof(T);
    return p;
  }
  FeatureMap map(int h, int w, int pad, int channels) {
    FeatureMap m{nullptr, h, w, pad, channels, channels};
    m.data = take<float>(static_cast<std::size_t>(m.span_floats()));
    return m;
  }
  [[nodiscard]] std::size_t offset() const { return (off_ + kAlign - 1) / kAlign * kAlign; }
  void seek(std::size_t off) { off_ = off; }

 private:
  std::byte* base_;
  std::size_t off_ = 0;
};

long slot_floats(const FeatureMap& g) { return (g.span_floats() + 15) / 16 * 16; }

Ring main_ring(Bump& b, int h, int w, int pad, int channels, int hist) {
  Ring r;
  r.hist = hist;
  r.cap = hist + 1;
  r.geom = {nullptr, h, w, pad, channels, channels};
  r.slot = slot_floats(r.geom);
  r.main = b.take<float>(static_cast<std::size_t>(r.cap * r.slot));
  return r;
}

void scratch_ring(Bump& b, Ring& r, int max_rollout) {
  if (r.hist == 0) return;
  r.scap = max_rollout == 0 ? r.cap : std::min(r.cap, max_rollout - 1);
  if (r.scap > 0) r.scratch = b.take<float>(static_cast<std::size_t>(r.scap * r.slot));
}

LayerState layer_state(Bump& b, const LayerP& l, const WorldP& w, int hx, int hy) {
  const int c = w.dim;
  const auto& lg = l.spatio.lng;
  const auto& sh = l.spatio.shrt;
  LayerState s;
  s.l1 = main_ring(b, hx, hy, lg.conv1.pad, c, lg.conv1.kt - 1);
  s.l2 = main_ring(b, hx, hy, lg.conv2.pad, c, lg.conv2.kt - 1);
  s.s1 = main_ring(b, hx, hy, sh.conv1.pad, c, sh.conv1.kt - 1);
  s.s2 = main_ring(b, hx, hy, sh.conv2.pad, c, sh.conv2.kt - 1);
  s.k = main_ring(b, hx, hy, 0, c, w.window - 1);
  s.v = main_ring(b, hx, hy, 0, c, w.window - 1);
  return s;
}

void plan_encoder(Bump& b, const TokenizerP& t, TokBufs& o) {
  o.runs = b.take<std::uint16_t>(
      static_cast<std::size_t>(kernels::label_conv_run_slots(t.gx, t.gy, t.gz)));
  o.counts = b.take<std::uint16_t>(static_cast<std::size_t>(t.gx) * t.gy);
  o.fx = b.map(t.gx, t.gy, 1, t.c1);
  o.fh = b.map(t.gx, t.gy, 1, t.c1);
  o.ft = b.map(t.gx, t.gy, 0, t.c1);
  o.hx = b.map(t.hx, t.hy, 1, t.c2);
  o.hh = b.map(t.hx, t.hy, 1, t.c2);
  o.ht = b.map(t.hx, t.hy, 0, t.c2);
  o.ze = b.take<float>(static_cast<std::size_t>(t.hx) * t.hy * t.code_dim);
  o.dist = b.take<float>(static_cast<std::size_t>(t.hx) * t.hy * t.codes);
  o.gn = b.take<double>(static_cast<std::size_t>(2) * t.gx * t.max_groups);
}

void plan_decoder(Bump& b, const TokenizerP& t, TokBufs& o) {
  const int d2 = t.dec_in.cout, d1 = t.dec_up.cout;
  o.zq = b.map(t.hx, t.hy, t.dec_in.pad, t.code_dim);
  o.dhx = b.map(t.hx, t.hy, 1, d2);
  o.dhh = b.map(t.hx, t.hy, 1, d2);
  o.dht = b.map(t.hx, t.hy, 0, d2);
  o.dfx = b.map(t.gx, t.gy, 1, d1);
  o.dfh = b.map(t.gx, t.gy, 1, d1);
  o.dft = b.map(t.gx, t.gy, 0, d1);
  o.out = b.take<float>(static_cast<std::size_t>(t.gx) * t.gy * t.gz * t.voxel_dim);
  o.gn = b.take<double>(static_cast<std::size_t>(2) * t.gx * t.max_groups);
}

void plan_world(Bump& b, const WorldP& w, int hx, int hy, WorldBufs& o) {
  const std::size_t cells = static_cast<std::size_t>(hx) * hy;
  const std::size_t c = static_cast<std::size_t>(w.dim);
  o.x0 = b.take<float>(cells * c);
  o.x1 = b.take<float>(cells * c);
  o.cat = b.take<float>(cells * 2 * c);
  o.q = b.take<float>(cells * c);
  o.ctx = b.take<float>(cells * c);
  o.tmp = b.take<float>(cells * c);
  o.o1 = b.take<float>(cells * c);
  o.hid = b.take<float>(cells * static_cast<std::size_t>(w.ffn));
  o.mid_pad = b.take<float>(static_cast<std::size_t>(kernels::map_floats(hx, hy, 1, w.dim)));
  o.mid_t = b.take<float>(cells * c);
  o.logits = w.codes > 0 ? b.take<float>(cells * static_cast<std::size_t>(w.codes)) : nullptr;
  o.cond = b.take<float>((w.encoder.size() + w.decoder.size()) * 8 * c);
  o.pose_tmp = b.take<float>(2 * static_cast<std::size_t>(std::max(1, w.max_pose_hidden)));
  o.gn = b.take<double>(static_cast<std::size_t>(2) * hx * w.max_groups);
}

void plan_geo(Bump& b, const GeoP& g, std::size_t voxels, GeoBufs& o) {
  const std::size_t c = static_cast<std::size_t>(g.channels);
  o.code = b.take<std::uint8_t>(voxels);
  o.h0 = b.take<float>(voxels * c);
  o.h1 = b.take<float>(voxels * c);
  o.u = b.take<float>(voxels * std::max(c, static_cast<std::size_t>(g.classes)));
  o.prior =
      g.history_path() ? b.take<float>(voxels * static_cast<std::size_t>(g.classes)) : nullptr;
}

void plan_aligned(Bump& b, const AlignedP& a, AlignedBufs& o) {
  const kernels::AlignedShape& s = a.shape;
  const std::size_t cells = static_cast<std::size_t>(s.cells_x()) * s.cells_y();
  const std::size_t voxels = static_cast<std::size_t>(s.nx) * s.ny * s.nz;
  const std::size_t k = static_cast<std::size_t>(s.classes);
  o.features = b.take<float>(cells * static_cast<std::size_t>(s.features()));
  o.prior = b.take<float>(voxels * k);
  o.known = b.take<float>(voxels);
  o.decoded = b.take<float>(cells * static_cast<std::size_t>(s.pool * s.pool) * s.nz * k);
  o.logits = b.take<float>(voxels * k);
  // Without voxel-context blocks the fusion MLP runs per voxel inside the finish
  // (kernels::aligned_finish), nothing stored; with them, as GEMMs over its input rows and hidden
  // volume, its output [voxels][K] kept for the finish.
  if (a.has_fusion) {
    if (!a.fusion_blocks.empty()) {
      o.fout = b.take<float>(voxels * k);
      const std::size_t h = static_cast<std::size_t>(a.fusion.hidden);
      o.xin = b.take<float>(voxels * static_cast<std::size_t>(a.fusion.inputs(s.classes)));
      o.h0 = b.take<float>(voxels * h);
      o.h1 = b.take<float>(voxels * h);
      o.u = b.take<float>(voxels * h);
    }
  }
}

// The largest input of a conv with more than one tap, all its frames (kernels/conv.cpp rounds
// them to bf16 there): the tokenizer's maps, HSTA's rings, the world model's middle blocks.
long bf16_conv_inputs(const Buffers& o, const Prepared& p, bool world, int hx, int hy) {
  long n = 0;
  const TokBufs& t = o.tok;
  for (const FeatureMap* m : {&t.fx, &t.fh, &t.hx, &t.hh, &t.zq, &t.dhx, &t.dhh, &t.dfx, &t.dfh})
    n = std::max(n, m->span_floats());
  if (world) {
    n = std::max(n, kernels::map_floats(hx, hy, 1, p.world.dim));
    for (const auto* v : {&o.world.enc, &o.world.dec})
      for (const LayerState& s : *v)
        for (const Ring* r : {&s.l1, &s.l2, &s.s1, &s.s2})
          n = std::max(n, r->cap * r->geom.span_floats());
  }
  return n;
}

}  // namespace

std::size_t plan_buffers(std::byte* base, const Prepared& p, int max_rollout, bool world, bool bf16,
                         Buffers* out) {
  Bump b(base);
  Buffers& o = *out;
  const TokenizerP& t = p.tok;
  o.world.enc.clear();
  o.world.dec.clear();
  o.state_begin = b.offset();
  if (world) {
    for (const LayerP& l : p.world.encoder)
      o.world.enc.push_back(layer_state(b, l, p.world, t.hx, t.hy));
    for (const LayerP& l : p.world.decoder)
      o.world.dec.push_back(layer_state(b, l, p.world, t.hx, t.hy));
  }
  const std::size_t voxels = static_cast<std::size_t>(t.gx) * t.gy * t.gz;
  const std::size_t history = p.has_geo       ? static_cast<std::size_t>(p.geo.history)
                              : p.has_aligned ? static_cast<std::size_t>(p.aligned.history)
                                              : 0;
  o.hist_labels = history > 0 ? b.take<std::uint8_t>(voxels * history) : nullptr;
  o.hist_pose = history > 0 ? b.take<FramePose>(history) : nullptr;
  o.state_end = b.offset();
  o.rollout_begin = o.state_end;
  for (auto* v : {&o.world.enc, &o.world.dec})
    for (LayerState& s : *v)
      for (Ring* r : {&s.l1, &s.l2, &s.s1, &s.s2, &s.k, &s.v}) scratch_ring(b, *r, max_rollout);
  o.rollout_end = b.offset();
  const std::size_t cells = static_cast<std::size_t>(t.hx) * t.hy;
  o.pending_tokens = b.take<std::int32_t>(cells);
  o.feed_tokens = b.take<std::int32_t>(cells);
  o.geo_prev = p.has_geo ? b.take<std::uint8_t>(voxels) : nullptr;
  o.geo_tok = p.has_geo && p.geo.token_input ? b.take<std::uint8_t>(voxels) : nullptr;
  o.aligned = {};
  if (p.has_aligned) plan_aligned(b, p.aligned, o.aligned);

  o.scratch_begin = b.offset();
  o.encode_bytes = o.decode_bytes = 0;
  if (p.has_tok) {
    plan_encoder(b, t, o.tok);
    o.encode_bytes = b.offset() - o.scratch_begin;
    b.seek(o.scratch_begin);
    plan_decoder(b, t, o.tok);
    o.decode_bytes = b.offset() - o.scratch_begin;
  }
  o.world_bytes = 0;
  if (world) {
    b.seek(o.scratch_begin);
    plan_world(b, p.world, t.hx, t.hy, o.world);
    o.world_bytes = b.offset() - o.scratch_begin;
  }
  o.geo_bytes = 0;
  if (p.has_geo) {
    b.seek(o.scratch_begin);
    plan_geo(b, p.geo, voxels, o.geo);
    o.geo_bytes = b.offset() - o.scratch_begin;
  }
  o.scratch_end =
      o.scratch_begin + std::max({o.encode_bytes, o.decode_bytes, o.world_bytes, o.geo_bytes});
  o.bf16_inputs = nullptr;
  o.bf16_inputs_len = 0;
  if (bf16) {
    b.seek(o.scratch_end);
    o.bf16_inputs_len = bf16_conv_inputs(o, p, world, t.hx, t.hy);
    o.bf16_inputs = b.take<std::uint16_t>(static_cast<std::size_t>(o.bf16_inputs_len));
    return b.offset();
  }
  return o.scratch_end;
}

}  // namespace occwm::engine
