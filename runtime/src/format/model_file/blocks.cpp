// Readers of the generic blocks (Linear, Conv2d, GroupNorm, LayerNorm, ResBlock2d): each checks
// its hyperparameters against sane bounds and the widths its enclosing graph implies, then takes
// its tensors with exactly the shapes those hyperparameters give.
#include <string>

#include "format/model_file/internal.h"

namespace occwm::detail {

Linear read_linear(GraphReader& r, const fbm::Linear* b, const std::string& where, int in,
                   int out) {
  const auto& l = r.need(b, where);
  Linear o;
  o.in = r.in_range(where, "in_features", l.in_features(), 1, kMaxChannels);
  o.out = r.in_range(where, "out_features", l.out_features(), 1, kMaxChannels);
  r.expect(where, "in_features", o.in, in, "the width of its input");
  r.expect(where, "out_features", o.out, out, "the width its output feeds");
  o.weight = r.tensor(where, "weight", l.weight(), {o.out, o.in});
  o.bias = r.tensor(where, "bias", l.bias(), {o.out});
  return o;
}

Conv2d read_conv2d(GraphReader& r, const fbm::Conv2d* b, const std::string& where, int in, int out,
                   int stride) {
  const auto& c = r.need(b, where);
  Conv2d o;
  o.in = r.in_range(where, "in_channels", c.in_channels(), 1, kMaxChannels);
  o.out = r.in_range(where, "out_channels", c.out_channels(), 1, kMaxChannels);
  r.expect(where, "in_channels", o.in, in, "the width of its input");
  r.expect(where, "out_channels", o.out, out, "the width its output feeds");
  o.kernel = r.in_range(where, "kernel", c.kernel(), 1, kMaxKernel);
  if (o.kernel % 2 == 0) r.fail(where, "kernel = " + std::to_string(o.kernel) + " is not odd");
  o.stride = r.in_range(where, "stride", c.stride(), 1, 8);
  r.expect(where, "stride", o.stride, stride, "the resolution of this stage");
  o.pad = r.in_range(where, "pad", c.pad(), 0, kMaxKernel);
  r.expect(where, "pad", o.pad, o.kernel / 2, "'same' padding of its kernel");
  o.weight = r.tensor(where, "weight", c.weight(), {o.out, o.in, o.kernel, o.kernel});
  o.bias = r.tensor(where, "bias", c.bias(), {o.out});
  return o;
}

GroupNorm read_group_norm(GraphReader& r, const fbm::GroupNorm* b, const std::string& where,
                          int channels) {
  const auto& g = r.need(b, where);
  GroupNorm o;
  o.channels = r.in_range(where, "channels", g.channels(), 1, kMaxChannels);
  r.expect(where, "channels", o.channels, channels, "the width of its input");
  o.groups = r.in_range(where, "groups", g.groups(), 1, o.channels);
  if (o.channels % o.groups != 0) {
    r.fail(where, "groups = " + std::to_string(o.groups) +
                      " does not divide channels = " + std::to_string(o.channels));
  }
  o.eps = r.eps(where, "eps", g.eps());
  o.weight = r.tensor(where, "weight", g.weight(), {o.channels});
  o.bias = r.tensor(where, "bias", g.bias(), {o.channels});
  return o;
}

LayerNorm read_layer_norm(GraphReader& r, const fbm::LayerNorm* b, const std::string& where,
                          int channels, bool affine) {
  const auto& n = r.need(b, where);
  LayerNorm o;
  o.channels = r.in_range(where, "channels", n.channels(), 1, kMaxChannels);
  r.expect(where, "channels", o.channels, channels, "the width of its input");
  o.eps = r.eps(where, "eps", n.eps());
  o.affine = n.affine();
  if (o.affine != affine) {
    r.fail(where, std::string("affine = ") + (o.affine ? "true" : "false") + ", expected " +
                      (affine ? "true" : "false"));
  }
  if (o.affine) {
    o.weight = r.tensor(where, "weight", n.weight(), {o.channels});
    o.bias = r.tensor(where, "bias", n.bias(), {o.channels});
  } else if (n.weight() >= 0 || n.bias() >= 0) {
    r.fail(where, "a LayerNorm without affine has no weight or bias");
  }
  return o;
}

ResBlock2d read_res_block(GraphReader& r, const fbm::ResBlock2d* b, const std::string& where,
                          int channels) {
  const auto& rb = r.need(b, where);
  ResBlock2d o;
  o.norm1 = read_group_norm(r, rb.norm1(), where + ".norm1", channels);
  o.conv1 = read_conv2d(r, rb.conv1(), where + ".conv1", channels, channels, 1);
  o.norm2 = read_group_norm(r, rb.norm2(), where + ".norm2", channels);
  o.conv2 = read_conv2d(r, rb.conv2(), where + ".conv2", channels, channels, 1);
  return o;
}

std::vector<ResBlock2d> read_res_blocks(
    GraphReader& r, const flatbuffers::Vector<flatbuffers::Offset<fbm::ResBlock2d>>* v,
    const std::string& where, int channels) {
  std::vector<ResBlock2d> out;
  if (v == nullptr) return out;
  r.in_range(where, "block count", v->size(), 0, kMaxLayers);
  for (flatbuffers::uoffset_t i = 0; i < v->size(); ++i) {
    out.push_back(read_res_block(r, v->Get(i), where + "[" + std::to_string(i) + "]", channels));
  }
  return out;
}

}  // namespace occwm::detail
