// The geometry-grounded head of variant roboocc-geo (format 1.1; history and soft prior 1.2):
// hyperparameters, then every block with the widths they imply. Weights must be finite (prior_scale
// is read as a number).
#include <cmath>
#include <string>

#include "format/model_file/description_reader.h"
#include "format/model_file/internal.h"

namespace occwm::detail {
namespace {

constexpr int kMaxGeoBlocks = 16;

}  // namespace

DepthwiseConv3d read_depthwise(GraphReader& r, const fbm::DepthwiseConv3d* b,
                               const std::string& where, int channels) {
  return desc::read_block<DepthwiseConv3d>(r, b, where, channels);
}

GeoHeadGraph read_geo_head(GraphReader& r, const fbm::GeoHead* g, const TokenizerGraph& tok) {
  const std::string where = "geo_head";
  const auto& h = r.need(g, where);
  GeoHeadGraph o;
  o.hidden = r.in_range(where, "hidden", h.hidden(), 1, 1024);
  o.embed_dim = r.in_range(where, "embed_dim", h.embed_dim(), 1, 1024);
  r.expect(where, "num_codes", h.num_codes(), GeoHeadGraph::kNumCodes,
           "the warp's codes (12 classes, unknown source, outside)");
  if (tok.num_classes + 2 != GeoHeadGraph::kNumCodes) {
    r.fail(where, "the warp codes need a tokenizer with " +
                      std::to_string(GeoHeadGraph::kNumCodes - 2) + " classes, this one has " +
                      std::to_string(tok.num_classes));
  }
  o.token_input = h.token_input();
  o.code_embed =
      r.tensor(where, "code_embed", h.code_embed(), {GeoHeadGraph::kNumCodes, o.embed_dim});
  if (o.token_input) {
    o.token_embed = r.tensor(where, "token_embed", h.token_embed(), {tok.num_classes, o.embed_dim});
  } else if (h.token_embed() >= 0) {
    r.fail(where, "token_embed is set but token_input is false");
  }
  const int in = o.embed_dim * (o.token_input ? 2 : 1) + GeoHeadGraph::kNumCodes + 3;
  o.proj_in = read_linear(r, h.proj_in(), where + ".proj_in", in, o.hidden);
  const auto* blocks = h.blocks();
  const int n = blocks == nullptr ? 0 : static_cast<int>(blocks->size());
  r.in_range(where, "blocks", n, 0, kMaxGeoBlocks);
  for (int i = 0; i < n; ++i) {
    const std::string bw = where + ".blocks." + std::to_string(i);
    const auto& b = r.need(blocks->Get(static_cast<flatbuffers::uoffset_t>(i)), bw);
    GeoBlock gb;
    gb.depthwise = read_depthwise(r, b.depthwise(), bw + ".depthwise", o.hidden);
    gb.pointwise = read_linear(r, b.pointwise(), bw + ".pointwise", o.hidden, o.hidden);
    o.blocks.push_back(std::move(gb));
  }
  o.proj_out = read_linear(r, h.proj_out(), where + ".proj_out", o.hidden, tok.num_classes);
  const TensorView s = r.tensor(where, "prior_scale", h.prior_scale(), {1});
  o.prior_scale = s.data[0];
  if (!std::isfinite(o.prior_scale)) r.fail(where, "prior_scale is not finite");
  o.history = r.in_range(where, "history", h.history(), 1, GeoHeadGraph::kMaxHistory);
  switch (h.prior()) {
    case fbm::GeoPrior::Nearest:
      o.prior = GeoHeadGraph::Prior::kNearest;
      break;
    case fbm::GeoPrior::Soft:
      o.prior = GeoHeadGraph::Prior::kSoft;
      break;
    default:
      r.fail(where, "prior " + std::to_string(static_cast<int>(h.prior())) + " is unknown");
  }
  o.empty_scale = h.empty_scale();
  if (!(o.empty_scale > 0.0f && o.empty_scale <= 1.0f)) {
    r.fail(where, "empty_scale " + std::to_string(o.empty_scale) + " is outside (0, 1]");
  }
  if (o.prior == GeoHeadGraph::Prior::kNearest && o.empty_scale != 1.0f)
    r.fail(where, "empty_scale applies to the soft prior only");
  switch (h.head_region()) {
    case fbm::GeoRegion::All:
      o.head_unknown_only = false;
      break;
    case fbm::GeoRegion::Unknown:
      o.head_unknown_only = true;
      break;
    default:
      r.fail(where,
             "head_region " + std::to_string(static_cast<int>(h.head_region())) + " is unknown");
  }
  o.rollout_feedback = h.rollout_feedback();
  if (o.rollout_feedback && o.history != 1)
    r.fail(where, "rollout_feedback needs history 1 (the history is " + std::to_string(o.history) +
                      " frames)");
  return o;
}

}  // namespace occwm::detail
