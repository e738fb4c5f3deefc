// Model formats 1.1 / 1.2, the roboocc-geo head: the shipped geometry model loads with its head,
// 1.1 heads keep loading, and damaged geo blocks and fields are refused with messages that name
// the problem.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "occwm/error.h"
#include "occwm/model_file.h"
#include "test_model_file_helpers.h"

namespace occwm {
namespace {

using Bytes = std::vector<std::uint8_t>;

const Bytes& geo_file() {
  static const Bytes b = test::file_bytes(std::filesystem::path(OCCWM_REPO_DIR) / "models" /
                                          "roboocc-geo-small.occwm");
  return b;
}

std::string refusal(const Bytes& bytes) { return test::load_refusal(bytes); }

void expect_refused(const Bytes& bytes, const std::string& needle) {
  const std::string msg = refusal(bytes);
  ASSERT_FALSE(msg.empty()) << "loaded, expected a refusal mentioning \"" << needle << "\"";
  EXPECT_NE(msg.find(needle), std::string::npos) << msg;
}

TEST(ModelFileGeo, TheShippedGeometryModelLoadsWithItsHead) {
  const ModelGraph g = load_model_from_memory(geo_file());
  EXPECT_EQ(g.info.format_major, 1u);
  EXPECT_EQ(g.info.format_minor, 2u);
  ASSERT_TRUE(g.has_world_model);
  ASSERT_TRUE(g.has_geo_head);
  EXPECT_EQ(g.geo.hidden, 16);
  EXPECT_EQ(g.geo.history, 16);
  EXPECT_EQ(g.geo.prior, GeoHeadGraph::Prior::kSoft);
  EXPECT_TRUE(g.geo.head_unknown_only);
  EXPECT_FALSE(g.geo.rollout_feedback);
  ASSERT_EQ(g.geo.blocks.size(), 3u);
  EXPECT_EQ(g.geo.blocks[2].depthwise.dilation, 4);
  EXPECT_TRUE(std::isfinite(g.geo.prior_scale));
}

TEST(ModelFileGeo, AGeoHeadNeedsFormat11) {
  test::ModelFileEditor e(geo_file());
  e.root["version_minor"] = 0;
  expect_refused(e.build(), "a geometry head needs model format 1.1");
}

TEST(ModelFileGeo, BadBlocksAreRefusedByName) {
  {
    test::ModelFileEditor e(geo_file());
    e.root["geo_head"]["blocks"][1]["depthwise"]["dilation"] = 9;
    expect_refused(e.build(), "geo_head.blocks.1.depthwise: dilation = 9 is outside 1..8");
  }
  {
    test::ModelFileEditor e(geo_file());
    e.root["geo_head"]["blocks"][0]["depthwise"]["kernel"] = 4;
    expect_refused(e.build(), "kernel 4 is not odd");
  }
  {
    test::ModelFileEditor e(geo_file());
    e.root["geo_head"]["token_embed"] = e.root["geo_head"]["code_embed"];
    expect_refused(e.build(), "token_embed is set but token_input is false");
  }
  {
    test::ModelFileEditor e(geo_file());
    e.root["geo_head"]["hidden"] = 8;
    expect_refused(e.build(), "geo_head");
  }
  {
    test::ModelFileEditor e(geo_file());
    e.root.erase("world_model");
    expect_refused(e.build(), "a geometry head needs a world model");
  }
}

TEST(ModelFileGeo, NonFinitePriorScaleIsRefused) {
  test::ModelFileEditor e(geo_file());
  const int t = e.tensor_index("geo_head.prior_scale");
  ASSERT_GE(t, 0);
  const auto buffer = e.root["tensors"][t]["buffer"].get<int>();
  const auto offset = e.root["buffers"][buffer]["offset"].get<std::uint64_t>();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(e.weights.data() + offset, &nan, sizeof nan);
  expect_refused(e.build(), "prior_scale is not finite");
}

// Format 1.2: the history / soft prior fields, as the shipped default carries them.
test::ModelFileEditor history_head() {
  test::ModelFileEditor e(geo_file());
  e.root["version_minor"] = 2;
  auto& h = e.root["geo_head"];
  h["history"] = 16;
  h["prior"] = "Soft";
  h["empty_scale"] = 0.8;
  h["head_region"] = "Unknown";
  h["rollout_feedback"] = false;
  return e;
}

TEST(ModelFileGeo, HistoryHeadsLoadAndFormat11HeadsKeepLoading) {
  {
    const ModelGraph g = load_model_from_memory(history_head().build());
    EXPECT_EQ(g.info.format_minor, 2u);
    EXPECT_EQ(g.geo.history, 16);
    EXPECT_EQ(g.geo.prior, GeoHeadGraph::Prior::kSoft);
    EXPECT_FLOAT_EQ(g.geo.empty_scale, 0.8f);
    EXPECT_TRUE(g.geo.head_unknown_only);
    EXPECT_FALSE(g.geo.rollout_feedback);
  }
  {  // a format 1.1 head: none of the new fields, which mean its behaviour
    test::ModelFileEditor e(geo_file());
    e.root["version_minor"] = 1;
    for (const char* k : {"history", "prior", "empty_scale", "head_region", "rollout_feedback"})
      e.root["geo_head"].erase(k);
    const ModelGraph g = load_model_from_memory(e.build());
    EXPECT_EQ(g.info.format_minor, 1u);
    EXPECT_EQ(g.geo.history, 1);
    EXPECT_EQ(g.geo.prior, GeoHeadGraph::Prior::kNearest);
    EXPECT_TRUE(g.geo.rollout_feedback);
    EXPECT_FALSE(g.geo.uses_format_1_2());
  }
}

TEST(ModelFileGeo, BadHistoryFieldsAreRefusedByName) {
  {
    auto e = history_head();
    e.root["version_minor"] = 1;
    expect_refused(e.build(), "need model format 1.2, the file says 1.1");
  }
  {
    auto e = history_head();
    e.root["version_minor"] = 5;
    expect_refused(e.build(), "this reader knows up to 1.4");
  }
  {
    auto e = history_head();
    e.root["geo_head"]["history"] = 65;
    expect_refused(e.build(), "history = 65 is outside 1..64");
  }
  {
    auto e = history_head();
    e.root["geo_head"]["rollout_feedback"] = true;
    expect_refused(e.build(), "rollout_feedback needs history 1");
  }
  {
    auto e = history_head();
    e.root["geo_head"]["empty_scale"] = 1.5;
    expect_refused(e.build(), "empty_scale 1.500000 is outside (0, 1]");
  }
  {
    auto e = history_head();
    e.root["geo_head"]["prior"] = "Nearest";
    expect_refused(e.build(), "empty_scale applies to the soft prior only");
  }
  {
    auto e = history_head();
    e.root["geo_head"]["prior"] = 7;
    expect_refused(e.build(), "prior 7 is unknown");
  }
}

}  // namespace
}  // namespace occwm
