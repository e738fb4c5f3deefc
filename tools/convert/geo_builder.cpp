// The roboocc-geo head from its config and tensors (occwm/model/geo.py, docs/model.md
// "roboocc-geo"): state_dict names code_embed.weight, token_embed.weight, proj_in.*,
// convs.<i>.weight (depthwise), points.<i>.* (pointwise), proj_out.*, prior_scale.
#include <string>
#include <vector>

#include "block_builder.h"
#include "config.h"
#include "description_writer.h"

namespace occwm::convert {

namespace {
constexpr int kNumCodes = 14;  // 0..11 classes, 12 unknown source, 13 outside
}

Offset<fbm::GeoHead> build_geo_head(BlockBuilder& b, const GeoConfig& c, int num_classes) {
  auto& fb = b.fb();
  const int e = c.embed_dim, h = c.hidden, k = c.kernel;
  const int code_embed = b.copy("code_embed.weight", {kNumCodes, e});
  const int token_embed = c.token_input ? b.copy("token_embed.weight", {num_classes, e}) : -1;
  const int in = e * (c.token_input ? 2 : 1) + kNumCodes + 3;
  const auto proj_in = b.linear("proj_in", in, h);
  std::vector<Offset<fbm::GeoBlock>> blocks;
  for (std::size_t i = 0; i < c.dilations.size(); ++i) {
    const std::string n = std::to_string(i);
    GeoBlock g;
    g.depthwise.kernel = k;
    g.depthwise.dilation = c.dilations[i];
    blocks.push_back(b.write<fbm::GeoBlock>("", g, h, "convs." + n, "points." + n));
  }
  const auto blocks_v = fb.CreateVector(blocks);
  const auto proj_out = b.linear("proj_out", h, num_classes);
  const int prior = b.copy("prior_scale", {1});
  return fbm::CreateGeoHead(
      fb, h, e, kNumCodes, c.token_input, code_embed, token_embed, proj_in, blocks_v, proj_out,
      prior, c.history, c.soft_prior ? fbm::GeoPrior::Soft : fbm::GeoPrior::Nearest,
      static_cast<float>(c.empty_scale),
      c.head_unknown_only ? fbm::GeoRegion::Unknown : fbm::GeoRegion::All, c.rollout_feedback);
}

}  // namespace occwm::convert
