// Readers of the generic blocks (Linear, Conv2d, GroupNorm, LayerNorm, ResBlock2d): their
// descriptions (occwm/block_description.h) walked over the file's tables; each checks its
// hyperparameters against sane bounds and the widths its enclosing graph implies, then takes its
// tensors with exactly the shapes those hyperparameters give.
#include <string>

#include "format/model_file/description_reader.h"
#include "format/model_file/internal.h"

namespace occwm::detail {

Linear read_linear(GraphReader& r, const fbm::Linear* b, const std::string& where, int in,
                   int out) {
  return desc::read_block<Linear>(r, b, where, in, out);
}

Conv2d read_conv2d(GraphReader& r, const fbm::Conv2d* b, const std::string& where, int in, int out,
                   int stride) {
  return desc::read_block<Conv2d>(r, b, where, in, out, stride);
}

GroupNorm read_group_norm(GraphReader& r, const fbm::GroupNorm* b, const std::string& where,
                          int channels) {
  return desc::read_block<GroupNorm>(r, b, where, channels);
}

LayerNorm read_layer_norm(GraphReader& r, const fbm::LayerNorm* b, const std::string& where,
                          int channels, bool affine) {
  return desc::read_block<LayerNorm>(r, b, where, channels, affine);
}

ResBlock2d read_res_block(GraphReader& r, const fbm::ResBlock2d* b, const std::string& where,
                          int channels) {
  return desc::read_block<ResBlock2d>(r, b, where, channels);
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
