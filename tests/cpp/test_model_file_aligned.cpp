// Model format 1.3 / 1.4, the roboocc-aligned model: the shipped file loads without a tokenizer,
// and damaged aligned blocks and fields are refused with messages that name the problem.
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

const Bytes& aligned_file() {
  static const Bytes b = test::file_bytes(std::filesystem::path(OCCWM_REPO_DIR) / "models" /
                                          "roboocc-aligned-small.occwm");
  return b;
}

void expect_refused(const Bytes& bytes, const std::string& needle) {
  const std::string msg = test::load_refusal(bytes);
  ASSERT_FALSE(msg.empty()) << "loaded, expected a refusal mentioning \"" << needle << "\"";
  EXPECT_NE(msg.find(needle), std::string::npos) << msg;
}

TEST(ModelFileAligned, TheShippedAlignedModelLoadsWithoutATokenizer) {
  const ModelGraph g = load_model_from_memory(aligned_file());
  EXPECT_EQ(g.info.format_major, 1u);
  EXPECT_EQ(g.info.format_minor, 4u);  // its residual gate
  EXPECT_EQ(g.aligned.gate_power, 2.0f);
  EXPECT_FALSE(g.has_tokenizer);
  ASSERT_TRUE(g.has_world_model);
  ASSERT_TRUE(g.has_aligned);
  EXPECT_FALSE(g.has_geo_head);
  EXPECT_EQ(g.aligned.num_classes, 13);
  EXPECT_EQ(g.info.classes.size(), 13u);
  EXPECT_EQ(g.info.classes[12].name, "person");
  EXPECT_EQ(g.aligned.pool, 2);
  EXPECT_EQ(g.aligned.history, 16);
  EXPECT_EQ(g.aligned.embed.in, 2 * 15 * 36);
  EXPECT_EQ(g.aligned.unpool.out, 2 * 2 * 36 * 13);
  EXPECT_EQ(g.world.codebook_size, 0);
  EXPECT_TRUE(g.world.token_table.empty());
  EXPECT_TRUE(std::isfinite(g.aligned.prior_scale));
}

TEST(ModelFileAligned, AnAlignedModelNeedsFormat13AndRefusesNewerMinors) {
  {
    test::ModelFileEditor e(aligned_file());
    e.root["version_minor"] = 2;
    expect_refused(e.build(), "an aligned world model needs model format 1.3, the file says 1.2");
  }
  {
    test::ModelFileEditor e(aligned_file());
    e.root["version_minor"] = 5;
    expect_refused(e.build(), "this reader knows up to 1.4");
  }
}

TEST(ModelFileAligned, TheResidualGateNeedsFormat14AndAPowerInRange) {
  {
    test::ModelFileEditor e(aligned_file());
    e.root["version_minor"] = 4;
    e.root["aligned"]["gate_power"] = 2.0;
    const ModelGraph g = load_model_from_memory(e.build());
    EXPECT_EQ(g.info.format_minor, 4u);
    EXPECT_EQ(g.aligned.gate_power, 2.0f);
  }
  {
    test::ModelFileEditor e(aligned_file());
    e.root["version_minor"] = 3;
    e.root["aligned"]["gate_power"] = 2.0;
    expect_refused(e.build(), "residual gate needs model format 1.4, the file says 1.3");
  }
  for (const double bad : {-1.0, 9.0}) {
    test::ModelFileEditor e(aligned_file());
    e.root["version_minor"] = 4;
    e.root["aligned"]["gate_power"] = bad;
    expect_refused(e.build(), "is outside [0, 8]");
  }
}

TEST(ModelFileAligned, BadBlocksAndFieldsAreRefusedByName) {
  const auto refused = [](auto edit, const std::string& needle) {
    test::ModelFileEditor e(aligned_file());
    edit(e.root);
    expect_refused(e.build(), needle);
  };
  refused([](auto& r) { r.erase("world_model"); }, "the aligned block needs a world model");
  refused([](auto& r) { r["aligned"]["pool"] = 7; }, "grid X and Y must be multiples of pool 7");
  refused([](auto& r) { r["aligned"]["history"] = 0; }, "history = 0 is outside 1..64");
  refused([](auto& r) { r["aligned"]["prior_eps"] = 0.0; }, "prior_eps 0.000000 is outside (0, 1]");
  refused([](auto& r) { r["aligned"]["empty_scale"] = 1.5; }, "empty_scale 1.500000 is outside");
  refused([](auto& r) { r["aligned"]["num_classes"] = 40; }, "num_classes = 40 is outside 2..32");
  refused([](auto& r) { r["aligned"]["grid"] = {60, 60}; }, "aligned: grid must have 3 values");
  refused([](auto& r) { r["aligned"].erase("fusion_out"); },
          "fusion_in and fusion_out come together");
  refused(  // the fusion's input width follows prior_known (+ 1 for the class mass)
      [](auto& r) { r["aligned"]["prior_known"] = !r["aligned"].value("prior_known", false); },
      "aligned.fusion_in");
  refused([](auto& r) { r["aligned"].erase("unpool"); }, "aligned.unpool: block is missing");
  refused([](auto& r) { r["world_model"]["codebook_size"] = 512; },
          "an aligned model has no tokens");
  refused([](auto& r) { r["world_model"]["head_proj"] = r["aligned"]["unpool"]; },
          "head_proj is set in an aligned model");
  refused([](auto& r) { r["tokenizer"] = nlohmann::ordered_json::object(); },
          "an aligned world model has no tokenizer block");
}

TEST(ModelFileAligned, NonFinitePriorScaleIsRefused) {
  test::ModelFileEditor e(aligned_file());
  const int t = e.tensor_index("world_model.prior_scale");
  ASSERT_GE(t, 0);
  const auto buffer = e.root["tensors"][t]["buffer"].get<int>();
  const auto offset = e.root["buffers"][buffer]["offset"].get<std::uint64_t>();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(e.weights.data() + offset, &nan, sizeof nan);
  expect_refused(e.build(), "prior_scale is not finite");
}

}  // namespace
}  // namespace occwm
