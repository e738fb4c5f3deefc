// The aligned block written from its description (occwm/block_description.h) by the converter:
// the shipped export converts to the graph the shipped file holds, and the description's rules
// refuse at conversion what the loader would refuse, naming the block and field.
#include <gtest/gtest.h>

#include <cstring>
#include <nlohmann/json.hpp>

#include "occwm/convert/convert.h"
#include "occwm/error.h"
#include "occwm/file_io.h"
#include "occwm/model_file.h"
#include "test_model_file_helpers.h"

namespace occwm {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const fs::path kExport = fs::path(OCCWM_REPO_DIR) / "models" / "roboocc-aligned-small";

// A copy of the shipped aligned export with its config.aligned edited.
fs::path edited_export(const std::string& name, const json& aligned_edits) {
  const fs::path dir = test::temp_path("convert-aligned-" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  for (const auto& f : fs::directory_iterator(kExport))
    fs::copy_file(f.path(), dir / f.path().filename());
  const auto text = read_file_bytes(dir / "model.json");
  json doc = json::parse(text.begin(), text.end());
  for (const auto& [k, v] : aligned_edits.items()) doc["config"]["aligned"][k] = v;
  write_file_atomic(dir / "model.json", doc.dump(1));
  // The tensor file records the config it was exported with: as an exporter of that config
  // would have written it.
  const auto st = read_file_bytes(dir / "world_model.safetensors");
  std::uint64_t n = 0;
  std::memcpy(&n, st.data(), 8);
  json header = json::parse(st.begin() + 8, st.begin() + 8 + static_cast<std::ptrdiff_t>(n));
  header["__metadata__"]["config"] = doc["config"].dump();
  std::string h = header.dump();
  h.append((8 - h.size() % 8) % 8, ' ');
  std::string out(8, '\0');
  const std::uint64_t len = h.size();
  std::memcpy(out.data(), &len, 8);
  out += h;
  out.append(st.begin() + 8 + static_cast<std::ptrdiff_t>(n), st.end());
  write_file_atomic(dir / "world_model.safetensors", out);
  return dir;
}

void expect_equal(const Linear& a, const Linear& b) {
  EXPECT_EQ(a.in, b.in);
  EXPECT_EQ(a.out, b.out);
  for (const auto* t : {&a.weight, &a.bias}) ASSERT_FALSE(t->empty());
  ASSERT_EQ(a.weight.numel(), b.weight.numel());
  EXPECT_EQ(std::memcmp(a.weight.data, b.weight.data, sizeof(float) * a.weight.numel()), 0);
  EXPECT_EQ(std::memcmp(a.bias.data, b.bias.data, sizeof(float) * a.bias.numel()), 0);
}

TEST(ConvertAligned, TheShippedExportGivesTheShippedGraph) {
  const ModelGraph want = load_model_from_memory(
      test::file_bytes(fs::path(OCCWM_REPO_DIR) / "models" / "roboocc-aligned-small.occwm"));
  const ModelGraph got = load_model_from_memory(convert::convert_export(kExport));
  ASSERT_TRUE(got.has_aligned);
  const AlignedGraph &a = got.aligned, &b = want.aligned;
  EXPECT_EQ(got.tokenizer.grid, want.tokenizer.grid);
  EXPECT_EQ(got.tokenizer.num_classes, want.tokenizer.num_classes);
  EXPECT_EQ(got.tokenizer.unknown_label, want.tokenizer.unknown_label);
  EXPECT_EQ(got.tokenizer.token_hw, want.tokenizer.token_hw);
  EXPECT_EQ(a.pool, b.pool);
  EXPECT_EQ(a.history, b.history);
  EXPECT_EQ(a.empty_scale, b.empty_scale);
  EXPECT_EQ(a.prior_eps, b.prior_eps);
  EXPECT_EQ(a.prior_known, b.prior_known);
  EXPECT_EQ(a.prior_scale, b.prior_scale);
  EXPECT_EQ(a.gate_power, b.gate_power);
  ASSERT_TRUE(a.has_fusion && b.has_fusion);
  expect_equal(a.embed, b.embed);
  expect_equal(a.unpool, b.unpool);
  expect_equal(a.fusion_in, b.fusion_in);
  expect_equal(a.fusion_out, b.fusion_out);
  EXPECT_EQ(a.fusion_blocks.size(), b.fusion_blocks.size());
}

TEST(ConvertAligned, TheDescriptionsRulesRefuseAtConversion) {
  const std::vector<std::pair<json, std::string>> cases = {
      {{{"pool", 7}}, "aligned: grid X and Y must be multiples of pool 7"},
      {{{"empty_scale", 1.5}}, "aligned: empty_scale 1.500000 is outside (0, 1]"},
      {{{"prior_eps", 0.0}}, "aligned: prior_eps 0.000000 is outside (0, 1]"},
      {{{"gate_power", 9.0}}, "aligned: gate_power 9.000000 is outside [0, 8]"},
      {{{"fusion_hidden", 0}, {"fusion_dilations", {1}}},
       "aligned: fusion_blocks need the fusion MLP (fusion_in, fusion_out)"},
  };
  int i = 0;
  for (const auto& [edit, needle] : cases) {
    const fs::path dir = edited_export(std::to_string(i++), edit);
    std::string msg;
    try {
      (void)convert::convert_export(dir);
    } catch (const FormatError& e) {
      msg = e.what();
    }
    EXPECT_NE(msg.find(needle), std::string::npos) << edit.dump() << ": " << msg;
    fs::remove_all(dir);
  }
}

}  // namespace
}  // namespace occwm
