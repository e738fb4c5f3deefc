#pragma once
// Shared by the model file loader's translation units (format/model_file/*.cpp); not installed.
#include <cstdint>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "occwm/block_description.h"
#include "occwm/model_graph.h"
#include "occwm_generated.h"

namespace occwm::detail {

namespace fbm = occwm::fbs::model;

// Bounds that keep a hostile file from asking for absurd sizes; generous for real models.
using desc::kMaxChannels;
using desc::kMaxKernel;
using desc::kMaxTemporalKernel;
inline constexpr int kMaxLayers = 64;
using desc::kMaxGridDim;
using desc::kMaxHeads;
using desc::kMaxWindow;
inline constexpr int kMaxRank = 6;
inline constexpr std::int64_t kMaxDim = std::int64_t{1} << 31;
inline constexpr std::size_t kMaxTensors = 1u << 20;

// A tensor of the file's table after the layout checks (in range, aligned, sized).
struct TensorSlot {
  std::string name;
  fbm::DType dtype = fbm::DType::F32;
  std::vector<std::int64_t> shape;
  const std::uint8_t* data = nullptr;
  std::uint64_t offset = 0;  // absolute in the file
  std::uint64_t size = 0;
  int quant_scales = -1;
  bool used = false;
};

const char* dtype_name(fbm::DType t);

// The byte-level facts of a file that passed check_layout (model_file_layout.cpp).
struct Layout {
  unsigned version_major = 0, version_minor = 0;
  std::uint64_t weights_offset = 0, weights_size = 0;
  std::vector<TensorSlot> tensors;
  std::vector<std::vector<std::string>> sources;  // per tensor
};

// Identifier, version, FlatBuffers verification, weight region, buffers and tensor table.
// Returns the verified root; `name` prefixes every message.
const fbm::Model& check_layout(std::span<const std::uint8_t> bytes, const std::string& name,
                               Layout& out);

// True when the 8 bytes at `trailer` are the trailer's magic (checksum.cpp).
bool model_trailer_magic_ok(const std::uint8_t* trailer);

// What every block reader needs: the file name for messages and the tensor table, whose
// entries are handed out once each.
class GraphReader {
 public:
  GraphReader(std::string file, std::vector<TensorSlot>& tensors)
      : file_(std::move(file)), tensors_(tensors) {}

  [[noreturn]] void fail(const std::string& where, const std::string& what) const;

  // A hyperparameter in [lo, hi], or the file is refused.
  int in_range(const std::string& where, const char* field, std::int64_t value, std::int64_t lo,
               std::int64_t hi) const;
  // `value` must equal `expected` (a value implied by the enclosing block); -1 accepts any.
  void expect(const std::string& where, const char* field, std::int64_t value,
              std::int64_t expected, const char* why) const;
  float eps(const std::string& where, const char* field, float value) const;

  // The float32 tensor `index` with exactly `shape`; marks it used (each tensor once).
  TensorView tensor(const std::string& where, const char* field, std::int32_t index,
                    const std::vector<std::int64_t>& shape);
  // Refuses tensors that no block referenced.
  void check_all_used() const;

  template <typename T>
  const T& need(const T* p, const std::string& where) const {
    if (p == nullptr) fail(where, "block is missing");
    return *p;
  }

 private:
  std::string file_;
  std::vector<TensorSlot>& tensors_;
};

std::string shape_str(const std::vector<std::int64_t>& shape);

// A name from the file as it may appear in a message: at most 200 characters, non-printable
// bytes replaced by '?'.
std::string printable(const std::string& s);

// Blocks (blocks.cpp; described in occwm/block_description.h). `in`/`out` are the widths the
// enclosing graph implies.
Linear read_linear(GraphReader& r, const fbm::Linear* b, const std::string& where, int in, int out);
Conv2d read_conv2d(GraphReader& r, const fbm::Conv2d* b, const std::string& where, int in, int out,
                   int stride);
GroupNorm read_group_norm(GraphReader& r, const fbm::GroupNorm* b, const std::string& where,
                          int channels);
LayerNorm read_layer_norm(GraphReader& r, const fbm::LayerNorm* b, const std::string& where,
                          int channels, bool affine);
ResBlock2d read_res_block(GraphReader& r, const fbm::ResBlock2d* b, const std::string& where,
                          int channels);
std::vector<ResBlock2d> read_res_blocks(
    GraphReader& r, const flatbuffers::Vector<flatbuffers::Offset<fbm::ResBlock2d>>* v,
    const std::string& where, int channels);

// The two graphs (tokenizer.cpp, world.cpp).
TokenizerGraph read_tokenizer(GraphReader& r, const fbm::Tokenizer* t);
// aligned: the world model of a roboocc-aligned file (no token table, no head_proj, codebook
// sizes 0; its input and output are the aligned block's).
WorldModelGraph read_world_model(GraphReader& r, const fbm::WorldModel* w,
                                 const TokenizerGraph& tok, bool aligned = false);
// The roboocc-geo head (geo.cpp); format 1.1.
GeoHeadGraph read_geo_head(GraphReader& r, const fbm::GeoHead* g, const TokenizerGraph& tok);
// A depthwise 3D conv of `channels` (geo.cpp): odd kernel <= 7, dilation 1..8.
DepthwiseConv3d read_depthwise(GraphReader& r, const fbm::DepthwiseConv3d* b,
                               const std::string& where, int channels);
// The roboocc-aligned block (aligned.cpp); format 1.3. Its grid and classes stand in
// for the tokenizer's (the model has none); the head needs the world model's width.
TokenizerGraph read_aligned_grid(GraphReader& r, const fbm::AlignedHead* a);
AlignedGraph read_aligned_head(GraphReader& r, const fbm::AlignedHead* a,
                               const TokenizerGraph& grid, int dim);

}  // namespace occwm::detail
