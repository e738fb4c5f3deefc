#include "engine/world_exec.h"

#include <algorithm>
#include <cmath>

#include "kernels/limits.h"

namespace occwm::engine {
namespace {

struct Ctx {
  const WorldP& w;
  const WorldBufs& b;
  const StepInput& in;
  const Exec& e;
  BlockTrace* trace;
  int hx, hy, cells;
};

FeatureMap dense(float* data, int hx, int hy, int channels, int stride) {
  return {data, hx, hy, 0, stride, channels};
}

// A causal conv whose newest input is frame f of `ring`: taps on frames f - kt + 1 .. f.
void causal_conv(const Ctx& c, const Conv& cv, const Ring& ring, const FeatureMap& out,
                 const FeatureMap* res) {
  FeatureMap frames[kernels::kMaxSegments];
  for (int t = 0; t < cv.kt; ++t) frames[t] = ring.frame(c.in.f - cv.kt + 1 + t, c.in.n);
  kernels::conv(cv.w.view(), cv.kt, cv.k, cv.k, 1, cv.pad, frames, out, res, Act::kRelu, c.e);
}

// HSTA: out = fuse([ReLU(conv2(ReLU(conv1(BN(x)))) + x)] for the long and short branch).
void spatio(const Ctx& c, const SpatioP& s, LayerState& st, const FeatureMap& x,
            const FeatureMap& y) {
  const int ch = c.w.dim;
  struct Side {
    const BranchP& br;
    Ring& r1;
    Ring& r2;
    int col;
  };
  for (const Side side : {Side{s.lng, st.l1, st.l2, 0}, Side{s.shrt, st.s1, st.s2, ch}}) {
    const FeatureMap n = side.r1.frame(c.in.f, c.in.n);
    kernels::channel_affine(x.data, x.stride, side.br.scale, side.br.shift, n, c.e);
    causal_conv(c, side.br.conv1, side.r1, side.r2.frame(c.in.f, c.in.n), nullptr);
    const FeatureMap half = dense(c.b.cat + side.col, c.hx, c.hy, ch, 2 * ch);
    causal_conv(c, side.br.conv2, side.r2, half, &x);
  }
  kernels::linear(s.fuse.view(), c.cells, c.b.cat, 2 * ch, y.data, y.stride, Act::kNone, c.e);
  trace_map(c.trace, s.name.c_str(), true, c.in.f, y);
}

// The per-frame conditions of a CCSA block: a1 b1 g1 a2 b2 g2 = modulation(SiLU(T_P)),
// T_P = fc2(SiLU(fc1(pose))); then 1 + b1 and 1 + b2 for modulate().
void conditions(const Ctx& c, const TemporalP& t, float* cond) {
  const int ch = c.w.dim;
  kernels::team_serial([&] {
    const int hid = t.pose_fc1->out;
    float* h1 = c.b.pose_tmp;
    float* h2 = c.b.pose_tmp + hid;
    kernels::linear_vector(t.pose_fc1->weight.data, t.pose_fc1->bias.data, hid, c.w.pose_dim,
                           c.in.pose, h1);
    for (int i = 0; i < hid; ++i) h1[i] = h1[i] / (1.0f + std::exp(-h1[i]));
    kernels::linear_vector(t.pose_fc2->weight.data, t.pose_fc2->bias.data, hid, hid, h1, h2);
    for (int i = 0; i < hid; ++i) h2[i] = h2[i] / (1.0f + std::exp(-h2[i]));
    kernels::linear_vector(t.modulation->weight.data, t.modulation->bias.data, 6 * ch, hid, h2,
                           cond);
    for (int i = 0; i < ch; ++i) {
      cond[6 * ch + i] = 1.0f + cond[ch + i];
      cond[7 * ch + i] = 1.0f + cond[4 * ch + i];
    }
  });
  const FeatureMap m{cond, 1, 1, 0, 6 * ch, 6 * ch};
  trace_map(c.trace, t.cond_name.c_str(), true, c.in.f, m);
}

// CCSA (pose) or pose-free temporal attention, per BEV cell across time.
void temporal(const Ctx& c, const TemporalP& t, LayerState& st, float* cond, const FeatureMap& x,
              const FeatureMap& y) {
  const int ch = c.w.dim;
  const AttentionP& a = t.attn;
  const long f = c.in.f, n = c.in.n;
  kernels::linear(a.q.view(), c.cells, x.data, ch, c.b.q, ch, Act::kNone, c.e);
  kernels::linear(a.k.view(), c.cells, x.data, ch, st.k.slot_data(f, n), ch, Act::kNone, c.e);
  kernels::linear(a.v.view(), c.cells, x.data, ch, st.v.slot_data(f, n), ch, Act::kNone, c.e);
  const int keys = static_cast<int>(std::min<long>(f + 1, a.window));
  const float* kp[kernels::kMaxAttentionKeys];
  const float* vp[kernels::kMaxAttentionKeys];
  for (int j = 0; j < keys; ++j) {
    kp[j] = st.k.slot_data(f - keys + 1 + j, n);
    vp[j] = st.v.slot_data(f - keys + 1 + j, n);
  }
  kernels::cell_attention(c.cells, a.heads, a.head_dim, c.b.q, kp, vp, keys, a.slopes.data(),
                          c.b.ctx, c.e);
  kernels::linear(a.o.view(), c.cells, c.b.ctx, ch, c.b.tmp, ch, Act::kNone, c.e);
  const float *alpha1 = nullptr, *mul1 = t.n1w, *add1 = t.n1b;
  const float *alpha2 = nullptr, *mul2 = t.n2w, *add2 = t.n2b;
  if (t.pose) {
    conditions(c, t, cond);
    alpha1 = cond;
    add1 = cond + 2 * ch;
    mul1 = cond + 6 * ch;
    alpha2 = cond + 3 * ch;
    add2 = cond + 5 * ch;
    mul2 = cond + 7 * ch;
  }
  kernels::residual_layer_norm(c.cells, ch, c.b.tmp, alpha1, x.data, t.eps, mul1, add1, c.b.o1,
                               c.e);
  kernels::linear(t.fc1.view(), c.cells, c.b.o1, ch, c.b.hid, t.ffn, Act::kSilu, c.e);
  kernels::linear(t.fc2.view(), c.cells, c.b.hid, t.ffn, c.b.tmp, ch, Act::kNone, c.e);
  kernels::residual_layer_norm(c.cells, ch, c.b.tmp, alpha2, c.b.o1, t.eps, mul2, add2, y.data,
                               c.e);
  trace_map(c.trace, t.name.c_str(), true, f, y);
}

}  // namespace

void run_world_step(const WorldP& w, const WorldBufs& b, std::vector<LayerState>& enc,
                    std::vector<LayerState>& dec, const StepInput& in, int hx, int hy,
                    std::int32_t* out_tokens, const Exec& e, BlockTrace* trace) noexcept {
  const Ctx c{w, b, in, e, trace, hx, hy, hx * hy};
  const int ch = w.dim;
  FeatureMap cur = dense(b.x0, hx, hy, ch, ch);
  FeatureMap other = dense(b.x1, hx, hy, ch, ch);
  if (in.aligned != nullptr) {
    const int features = in.aligned->shape.features();
    kernels::linear(in.aligned->embed.view(), c.cells, in.ab->features, features, cur.data, ch,
                    Act::kNone, e);
    trace_map(trace, "aligned.embed", true, in.f, cur);
  } else {
    kernels::embed_tokens(in.tokens, w.token_table, cur, e);
    trace_map(trace, "input_embed", true, in.f, cur);
  }
  float* cond = b.cond;
  for (size_t i = 0; i < w.encoder.size(); ++i, cond += 8 * ch) {
    spatio(c, w.encoder[i].spatio, enc[i], cur, other);
    std::swap(cur, other);
    temporal(c, w.encoder[i].temporal, enc[i], cond, cur, other);
    std::swap(cur, other);
  }
  const FeatureMap pad{b.mid_pad, hx, hy, 1, ch, ch};
  kernels::team_serial([&] { kernels::clear_border(pad); });  // region shared with the tokenizer
  const FeatureMap t = dense(b.mid_t, hx, hy, ch, ch);
  for (const ResBlockP& blk : w.middle) {
    res_block(blk, cur, pad, t, b.gn, e);
    trace_map(trace, blk.name.c_str(), true, in.f, cur);
  }
  for (size_t i = 0; i < w.decoder.size(); ++i, cond += 8 * ch) {
    temporal(c, w.decoder[i].temporal, dec[i], cond, cur, other);
    std::swap(cur, other);
    spatio(c, w.decoder[i].spatio, dec[i], cur, other);
    std::swap(cur, other);
  }
  kernels::residual_layer_norm(c.cells, ch, cur.data, nullptr, nullptr, w.head_eps, w.head_w,
                               w.head_b, b.tmp, e);
  if (in.aligned != nullptr) {
    const kernels::AlignedShape& s = in.aligned->shape;
    const int per_cell = s.pool * s.pool * s.nz * s.classes;
    kernels::linear(in.aligned->unpool.view(), c.cells, b.tmp, ch, in.ab->decoded, per_cell,
                    Act::kNone, e);
    trace_map(trace, "aligned.unpool", true, in.f,
              dense(in.ab->decoded, hx, hy, per_cell, per_cell));
    return;
  }
  kernels::linear(w.head.view(), c.cells, b.tmp, ch, b.logits, w.codes, Act::kNone, e);
  trace_map(trace, "logits", true, in.f, dense(b.logits, hx, hy, w.codes, w.codes));
  kernels::argmax_rows(c.cells, w.codes, b.logits, out_tokens, e);
}

}  // namespace occwm::engine
