#include "test_full_recompute.h"

#include <algorithm>
#include <cmath>

#include "engine/blocks.h"
#include "engine/prepared.h"
#include "engine/session_state.h"
#include "kernels/conv.h"
#include "kernels/ops.h"

namespace occwm::testing {
namespace {

using engine::Conv;
using kernels::Act;
using kernels::Exec;
using kernels::FeatureMap;
using Seq = std::vector<std::vector<float>>;  // per frame, a padded or dense map's floats

struct Dims {
  int hx, hy, cells, c;
};

FeatureMap map_of(std::vector<float>& v, const Dims& d, int pad, int channels, int stride) {
  return {v.data(), d.hx, d.hy, pad, stride, channels};
}

// y[t] = causal conv over x[t - kt + 1 .. t] (zeros before 0), x padded by conv.pad.
Seq causal_conv(const Conv& cv, Seq& x, const Dims& d, int out_pad, Seq* res, const Exec& e) {
  const int T = static_cast<int>(x.size());
  std::vector<float> zero(static_cast<size_t>(kernels::map_floats(d.hx, d.hy, cv.pad, d.c)), 0.0f);
  Seq y(T, std::vector<float>(static_cast<size_t>(kernels::map_floats(d.hx, d.hy, out_pad, d.c))));
  for (int t = 0; t < T; ++t) {
    std::vector<FeatureMap> frames;
    for (int j = t - cv.kt + 1; j <= t; ++j)
      frames.push_back(map_of(j < 0 ? zero : x[j], d, cv.pad, d.c, d.c));
    FeatureMap out = map_of(y[t], d, out_pad, d.c, d.c);
    FeatureMap r;
    if (res) r = map_of((*res)[t], d, 0, d.c, d.c);
    kernels::conv(cv.w.view(), cv.kt, cv.k, cv.k, 1, cv.pad, frames.data(), out, res ? &r : nullptr,
                  Act::kRelu, e);
  }
  return y;
}

Seq spatio(const engine::SpatioP& s, Seq& x, const Dims& d, const Exec& e) {
  const int T = static_cast<int>(x.size());
  Seq cat(T, std::vector<float>(static_cast<size_t>(d.cells) * 2 * d.c));
  int col = 0;
  for (const engine::BranchP* br : {&s.lng, &s.shrt}) {
    Seq n(T, std::vector<float>(
                 static_cast<size_t>(kernels::map_floats(d.hx, d.hy, br->conv1.pad, d.c))));
    for (int t = 0; t < T; ++t)
      kernels::channel_affine(x[t].data(), d.c, br->scale, br->shift,
                              map_of(n[t], d, br->conv1.pad, d.c, d.c), e);
    Seq a = causal_conv(br->conv1, n, d, br->conv2.pad, nullptr, e);
    Seq b = causal_conv(br->conv2, a, d, 0, &x, e);
    for (int t = 0; t < T; ++t)
      for (int m = 0; m < d.cells; ++m)
        std::copy_n(b[t].data() + static_cast<size_t>(m) * d.c, d.c,
                    cat[t].data() + static_cast<size_t>(m) * 2 * d.c + col);
    col += d.c;
  }
  Seq y(T, std::vector<float>(static_cast<size_t>(d.cells) * d.c));
  for (int t = 0; t < T; ++t)
    kernels::linear(s.fuse.view(), d.cells, cat[t].data(), 2 * d.c, y[t].data(), d.c, Act::kNone,
                    e);
  return y;
}

std::vector<float> conditions(const engine::TemporalP& t, const std::array<float, 18>& pose) {
  const int hid = t.pose_fc1->out;
  std::vector<float> h1(hid), h2(hid), c(static_cast<size_t>(t.modulation->out));
  kernels::linear_vector(t.pose_fc1->weight.data, t.pose_fc1->bias.data, hid, 18, pose.data(),
                         h1.data());
  for (float& v : h1) v = v / (1.0f + std::exp(-v));
  kernels::linear_vector(t.pose_fc2->weight.data, t.pose_fc2->bias.data, hid, hid, h1.data(),
                         h2.data());
  for (float& v : h2) v = v / (1.0f + std::exp(-v));
  kernels::linear_vector(t.modulation->weight.data, t.modulation->bias.data, t.modulation->out, hid,
                         h2.data(), c.data());
  return c;
}

Seq temporal(const engine::TemporalP& tp, Seq& x, const Dims& d,
             const std::vector<std::array<float, 18>>& conds, const Exec& e) {
  const int T = static_cast<int>(x.size());
  const auto& a = tp.attn;
  const size_t n = static_cast<size_t>(d.cells) * d.c;
  Seq q(T, std::vector<float>(n)), k(T, std::vector<float>(n)), v(T, std::vector<float>(n));
  for (int t = 0; t < T; ++t) {
    kernels::linear(a.q.view(), d.cells, x[t].data(), d.c, q[t].data(), d.c, Act::kNone, e);
    kernels::linear(a.k.view(), d.cells, x[t].data(), d.c, k[t].data(), d.c, Act::kNone, e);
    kernels::linear(a.v.view(), d.cells, x[t].data(), d.c, v[t].data(), d.c, Act::kNone, e);
  }
  Seq y(T, std::vector<float>(n));
  std::vector<float> ctx(n), att(n), o1(n), hid(static_cast<size_t>(d.cells) * tp.ffn), f(n);
  for (int t = 0; t < T; ++t) {
    std::vector<const float*> kp, vp;
    for (int j = std::max(0, t - a.window + 1); j <= t; ++j) {
      kp.push_back(k[j].data());
      vp.push_back(v[j].data());
    }
    kernels::cell_attention(d.cells, a.heads, a.head_dim, q[t].data(), kp.data(), vp.data(),
                            static_cast<int>(kp.size()), a.slopes.data(), ctx.data(), e);
    kernels::linear(a.o.view(), d.cells, ctx.data(), d.c, att.data(), d.c, Act::kNone, e);
    std::vector<float> c, mul1(d.c), mul2(d.c);
    const float *alpha1 = nullptr, *alpha2 = nullptr, *add1 = tp.n1b, *add2 = tp.n2b;
    const float *m1 = tp.n1w, *m2 = tp.n2w;
    if (tp.pose) {
      c = conditions(tp, conds[t]);
      for (int i = 0; i < d.c; ++i) {
        mul1[i] = 1.0f + c[d.c + i];
        mul2[i] = 1.0f + c[4 * d.c + i];
      }
      alpha1 = c.data();
      add1 = c.data() + 2 * d.c;
      alpha2 = c.data() + 3 * d.c;
      add2 = c.data() + 5 * d.c;
      m1 = mul1.data();
      m2 = mul2.data();
    }
    kernels::residual_layer_norm(d.cells, d.c, att.data(), alpha1, x[t].data(), tp.eps, m1, add1,
                                 o1.data(), e);
    kernels::linear(tp.fc1.view(), d.cells, o1.data(), d.c, hid.data(), tp.ffn, Act::kNone, e);
    kernels::silu_inplace(hid.data(), static_cast<long>(hid.size()), e);
    kernels::linear(tp.fc2.view(), d.cells, hid.data(), tp.ffn, f.data(), d.c, Act::kNone, e);
    kernels::residual_layer_norm(d.cells, d.c, f.data(), alpha2, o1.data(), tp.eps, m2, add2,
                                 y[t].data(), e);
  }
  return y;
}

}  // namespace

std::vector<std::vector<float>> full_recompute(const Model& model,
                                               const std::vector<std::vector<std::int32_t>>& tokens,
                                               const std::vector<std::array<float, 18>>& conds,
                                               KernelIsa isa) {
  const engine::Prepared& p = model.prepared();
  const engine::WorldP& w = p.world;
  const Dims d{p.tok.hx, p.tok.hy, p.tok.hx * p.tok.hy, w.dim};
  const Exec e{1, engine::resolve_isa(isa)};
  const int T = static_cast<int>(tokens.size());
  Seq x(T, std::vector<float>(static_cast<size_t>(d.cells) * d.c));
  for (int t = 0; t < T; ++t)
    kernels::embed_tokens(tokens[t].data(), w.token_table, map_of(x[t], d, 0, d.c, d.c), e);
  for (const auto& l : w.encoder) {
    x = spatio(l.spatio, x, d, e);
    x = temporal(l.temporal, x, d, conds, e);
  }
  std::vector<float> pad(static_cast<size_t>(kernels::map_floats(d.hx, d.hy, 1, d.c)), 0.0f);
  std::vector<float> tmp(static_cast<size_t>(d.cells) * d.c);
  std::vector<double> gn(static_cast<size_t>(2) * d.hx * std::max(1, w.max_groups));
  for (int t = 0; t < T; ++t)
    for (const auto& blk : w.middle)
      engine::res_block(blk, map_of(x[t], d, 0, d.c, d.c), map_of(pad, d, 1, d.c, d.c),
                        map_of(tmp, d, 0, d.c, d.c), gn.data(), e);
  for (const auto& l : w.decoder) {
    x = temporal(l.temporal, x, d, conds, e);
    x = spatio(l.spatio, x, d, e);
  }
  std::vector<std::vector<float>> logits(
      T, std::vector<float>(static_cast<size_t>(d.cells) * w.codes));
  for (int t = 0; t < T; ++t) {
    kernels::residual_layer_norm(d.cells, d.c, x[t].data(), nullptr, nullptr, w.head_eps, w.head_w,
                                 w.head_b, tmp.data(), e);
    kernels::linear(w.head.view(), d.cells, tmp.data(), d.c, logits[t].data(), w.codes, Act::kNone,
                    e);
  }
  return logits;
}

}  // namespace occwm::testing
