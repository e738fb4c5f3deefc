// Building blocks shared by the tokenizer and the world model executors.
#pragma once

#include "engine/prepared.h"
#include "kernels/conv.h"
#include "kernels/ops.h"
#include "kernels/parallel.h"
#include "occwm/trace.h"

namespace occwm::engine {

using kernels::Act;
using kernels::Exec;
using kernels::FeatureMap;

inline void trace_map(BlockTrace* t, const char* name, bool world, long frame,
                      const FeatureMap& m) noexcept {
  if (t != nullptr) {
    kernels::team_serial([&] {
      t->on_block({name, world, frame, m.data, m.h, m.w, m.pad, m.stride, m.channels});
    });
  }
}

// A 2D conv of a prepared Conv over one map.
inline void conv2d(const Conv& c, const FeatureMap& in, const FeatureMap& out,
                   const FeatureMap* res, Act act, const Exec& e) noexcept {
  kernels::conv(c.w.view(), 1, c.k, c.k, c.stride, c.pad, &in, out, res, act, e);
}

inline void group_norm(const GroupNormP& g, const FeatureMap& in, const FeatureMap& out, bool silu,
                       double* partial, const Exec& e) noexcept {
  kernels::group_norm(in, g.groups, g.eps, g.gamma, g.beta, silu, out, partial, e);
}

// x += conv2(SiLU(GN2(conv1(SiLU(GN1(x)))))) with h (pad >= 1) and t as scratch.
inline void res_block(const ResBlockP& b, const FeatureMap& x, const FeatureMap& h,
                      const FeatureMap& t, double* partial, const Exec& e) noexcept {
  group_norm(b.norm1, x, h, true, partial, e);
  conv2d(b.conv1, h, t, nullptr, Act::kNone, e);
  group_norm(b.norm2, t, h, true, partial, e);
  conv2d(b.conv2, h, x, &x, Act::kNone, e);
}

}  // namespace occwm::engine
