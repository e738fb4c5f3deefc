#pragma once
// Writes typed blocks (schema/occwm.fbs) into a FlatBufferBuilder, taking each block's tensors
// from the pool by their exported names with the shapes the hyperparameters imply.
//
// Every child object and every tensor is created in its own statement, in a fixed order: the
// output must not depend on the compiler's order of evaluating function arguments.
#include <flatbuffers/flatbuffers.h>

#include <string>

#include "occwm_generated.h"
#include "tensor_pool.h"

namespace occwm::convert {

namespace fbm = occwm::fbs::model;
using flatbuffers::Offset;
template <typename T>
using OffsetVector = Offset<flatbuffers::Vector<Offset<T>>>;

class BlockBuilder {
 public:
  BlockBuilder(flatbuffers::FlatBufferBuilder& fb, TensorPool& pool, std::string part)
      : fb_(fb), pool_(pool), part_(std::move(part)) {}

  flatbuffers::FlatBufferBuilder& fb() { return fb_; }
  TensorPool& pool() { return pool_; }
  const std::string& part() const { return part_; }

  int copy(const std::string& name, const Shape& shape, const Shape& stored = {}) {
    return pool_.copy(part_, name, shape, stored);
  }

  // `o` written from its description (occwm/block_description.h) as a `Table`, its tensors
  // `export_prefix`.* of this part; ctx as its describe() takes it. Defined in
  // description_writer.h, which callers include.
  template <typename Table, typename Block, typename... Ctx>
  Offset<Table> write(const std::string& export_prefix, Block& o, Ctx&&... ctx);

  // `name`.weight (out, in) and `name`.bias (out).
  Offset<fbm::Linear> linear(const std::string& name, int in, int out);
  // A 1x1x1 Conv3d (out, in, 1, 1, 1) stored as the Linear it is.
  Offset<fbm::Linear> pointwise_conv3d(const std::string& name, int in, int out);
  Offset<fbm::Conv2d> conv2d(const std::string& name, int in, int out, int kernel, int stride,
                             int pad);
  Offset<fbm::GroupNorm> group_norm(const std::string& name, int channels, int groups, float eps);
  Offset<fbm::LayerNorm> layer_norm(const std::string& name, int channels, float eps, bool affine);
  Offset<fbm::ResBlock2d> res_block(const std::string& name, int channels, int groups, float eps);
  // `prefix`.0 .. `prefix`.(count-1)
  OffsetVector<fbm::ResBlock2d> res_blocks(const std::string& prefix, int count, int channels,
                                           int groups, float eps);

 private:
  flatbuffers::FlatBufferBuilder& fb_;
  TensorPool& pool_;
  std::string part_;
};

struct TokenizerConfig;
struct WorldConfig;
struct GeoConfig;
struct AlignedConfig;

// The tokenizer graph; `codebook` receives the codebook's values for the world model.
Offset<fbm::Tokenizer> build_tokenizer(BlockBuilder& b, const TokenizerConfig& c,
                                       std::vector<float>& codebook);
// The world model graph; `codebook` is the tokenizer's, which input_embed.codebook must equal.
// aligned: the world model of an aligned model (no token table, no head_proj, no codebook; its
// head norm is "norm"); `codebook` is then unused.
Offset<fbm::WorldModel> build_world_model(BlockBuilder& b, const WorldConfig& c,
                                          const std::vector<float>& codebook, bool aligned = false);
// The roboocc-aligned block (aligned_builder.cpp) from the world model's part: embed, unpool,
// prior_scale, fuse_in / fuse_out; `dim` is the world model's width.
Offset<fbm::AlignedHead> build_aligned_head(BlockBuilder& b, const AlignedConfig& c, int dim,
                                            int unknown_label);
// The roboocc-geo head (geo_builder.cpp); `num_classes` is the tokenizer's.
Offset<fbm::GeoHead> build_geo_head(BlockBuilder& b, const GeoConfig& c, int num_classes);

}  // namespace occwm::convert
