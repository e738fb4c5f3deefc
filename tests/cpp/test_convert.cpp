// The converter on damaged exports: a copy of the fixture's small/roboocc export with tensors
// removed, added, reshaped or changed, or model.json edited. Each must be refused with a
// message naming every offending tensor, and nothing may be written.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <iterator>
#include <map>
#include <tuple>

#include "occwm/convert/convert.h"
#include "occwm/convert/safetensors.h"
#include "occwm/convert/tensor_checks.h"
#include "occwm/error.h"
#include "occwm/file_io.h"
#include "occwm/model_file.h"
#include "test_model_file_helpers.h"

namespace occwm {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct Tensor {
  std::string dtype;
  std::vector<std::int64_t> shape;
  std::vector<std::uint8_t> data;
};

// An editable export: model.json and both tensor files in memory.
struct Export {
  json doc;
  std::map<std::string, std::map<std::string, Tensor>> parts;  // part -> name -> tensor
  std::map<std::string, std::map<std::string, std::string>> metadata;

  static Export load(const fs::path& dir) {
    Export e;
    const auto text = read_file_bytes(dir / "model.json");
    e.doc = json::parse(text.begin(), text.end());
    for (const char* part : {"tokenizer", "world_model"}) {
      const auto f = convert::read_safetensors(dir / (std::string(part) + ".safetensors"));
      for (const auto& [name, t] : f.tensors) {
        const auto d = f.data(t);
        e.parts[part][name] = Tensor{t.dtype, t.shape, {d.begin(), d.end()}};
      }
      e.metadata[part] = f.metadata;
    }
    return e;
  }

  // Keeps model.json's tensor table in step with the files (as the exporter writes it).
  void set(const std::string& part, const std::string& name, Tensor t) {
    doc[part]["tensors"][name] = {
        {"dtype", t.dtype}, {"shape", t.shape}, {"sha256", convert::sha256_hex(t.data)}};
    parts[part][name] = std::move(t);
  }
  // After editing a tensor's bytes in place: model.json's sha256 follows, as an exporter that
  // wrote those values would record it.
  void rehash(const std::string& part, const std::string& name) {
    doc[part]["tensors"][name]["sha256"] = convert::sha256_hex(parts.at(part).at(name).data);
  }
  void erase(const std::string& part, const std::string& name) {
    doc[part]["tensors"].erase(name);
    parts[part].erase(name);
  }

  fs::path write(const fs::path& dir) const {
    fs::remove_all(dir);
    fs::create_directories(dir);
    write_file_atomic(dir / "model.json", doc.dump(1));
    for (const auto& [part, tensors] : parts) {
      json header = json::object();
      std::vector<std::uint8_t> data;
      for (const auto& [name, t] : tensors) {
        header[name] = {{"dtype", t.dtype},
                        {"shape", t.shape},
                        {"data_offsets", {data.size(), data.size() + t.data.size()}}};
        data.insert(data.end(), t.data.begin(), t.data.end());
      }
      header["__metadata__"] = metadata.at(part);
      std::string h = header.dump();
      h.append((8 - h.size() % 8) % 8, ' ');
      const std::uint64_t n = h.size();
      std::string out(8, '\0');
      std::memcpy(out.data(), &n, 8);
      out += h;
      out.append(data.begin(), data.end());
      write_file_atomic(dir / (part + ".safetensors"), out);
    }
    return dir;
  }
};

const Export& base() {
  static const Export e = Export::load(test::export_dir("small", "roboocc"));
  return e;
}

// One directory per test and process: ctest runs the tests in parallel.
fs::path scratch() {
  return test::temp_path(::testing::UnitTest::GetInstance()->current_test_info()->name());
}

// Removes the test's scratch directory when the test ends.
class ConvertExport : public ::testing::Test {
 protected:
  void TearDown() override { fs::remove_all(scratch()); }
};
using ConvertCli = ConvertExport;

std::string refusal(const Export& e) {
  const fs::path dir = e.write(scratch());
  try {
    (void)convert::convert_export(dir);
  } catch (const FormatError& err) {
    return err.what();
  }
  return "";
}

void expect_refused(const Export& e, const std::vector<std::string>& needles) {
  const std::string msg = refusal(e);
  ASSERT_FALSE(msg.empty()) << "converted; expected a refusal";
  for (const auto& n : needles) EXPECT_NE(msg.find(n), std::string::npos) << n << "\n" << msg;
}

TEST_F(ConvertExport, RewrittenExportConvertsToTheSameFile) {
  const fs::path dir = base().write(scratch());
  const auto bytes = convert::convert_export(dir);
  EXPECT_EQ(bytes, test::file_bytes(test::model_path("small-roboocc")));
}

TEST_F(ConvertExport, MissingTensorsAreListed) {
  Export e = base();
  e.erase("world_model", "head.proj.bias");
  e.erase("tokenizer", "encoder.res_full.0.conv1.weight");
  e.erase("world_model", "encoder.layers.1.hsta.long.norm.running_var");
  expect_refused(e,
                 {"3 problems", "missing tokenizer.encoder.res_full.0.conv1.weight [32, 32, 3, 3]",
                  "missing world_model.head.proj.bias [512]",
                  "missing world_model.encoder.layers.1.hsta.long.norm.running_var [32]"});
  // A tensor model.json lists but the file lacks.
  Export f = base();
  f.parts["world_model"].erase("head.proj.bias");
  expect_refused(f, {"listed in model.json but not in the file: head.proj.bias"});
}

TEST_F(ConvertExport, ExtraTensorsAreListed) {
  Export e = base();
  e.set("world_model", "encoder.layers.9.ccsa.attn.q_proj.weight",
        {"F32", {4}, std::vector<std::uint8_t>(16)});
  e.set("tokenizer", "extra", {"F32", {1}, std::vector<std::uint8_t>(4)});
  expect_refused(e, {"not consumed tokenizer.extra",
                     "not consumed world_model.encoder.layers.9.ccsa.attn.q_proj.weight"});
}

TEST_F(ConvertExport, WrongShapesAndDtypesAreListed) {
  Export e = base();
  Tensor t = e.parts["world_model"]["head.proj.weight"];
  t.shape = {32, 512};
  e.set("world_model", "head.proj.weight", t);
  Tensor s = e.parts["tokenizer"]["decoder.classifier.bias"];
  s.dtype = "I32";
  e.set("tokenizer", "decoder.classifier.bias", s);
  expect_refused(e, {"wrong shape world_model.head.proj.weight is [32, 512], expected [512, 32]",
                     "wrong dtype tokenizer.decoder.classifier.bias is I32, expected F32"});
}

TEST_F(ConvertExport, CodebookMustEqualTheTokenizersBitForBit) {
  Export e = base();
  auto& cb = e.parts["world_model"]["input_embed.codebook"].data;
  cb[400] ^= 1;  // one bit of element 100
  e.rehash("world_model", "input_embed.codebook");
  expect_refused(e,
                 {"input_embed.codebook differs from the tokenizer's codebook.embedding.weight in "
                  "1 elements (first at flat index 100)"});
}

TEST_F(ConvertExport, TensorBytesMustHaveModelJsonsSha256) {
  Export e = base();
  auto& t = e.parts["world_model"].begin()->second;
  const std::string name = e.parts["world_model"].begin()->first;
  t.data[3] ^= 0x01;  // one flipped bit, model.json unchanged
  Export missing = base();
  const std::string tok = missing.parts["tokenizer"].begin()->first;
  missing.doc["tokenizer"]["tensors"][tok].erase("sha256");
  expect_refused(e, {"sha256 differs from model.json", name});
  expect_refused(missing, {"sha256 differs from model.json", tok + " (no sha256 in model.json)"});
}

TEST_F(ConvertExport, NonFiniteWeightsAreRefusedByName) {
  Export e = base();
  const std::string a = std::next(e.parts["world_model"].begin(), 1)->first;
  const std::string b = std::next(e.parts["world_model"].begin(), 2)->first;
  for (const auto& [name, v] : {std::pair<std::string, float>{a, std::nanf("")},
                                std::pair<std::string, float>{b, -INFINITY}}) {
    auto& t = e.parts["world_model"][name].data;
    ASSERT_GE(t.size(), 8u);
    std::memcpy(t.data() + 4, &v, sizeof v);
    e.rehash("world_model", name);  // only the values are wrong, not the table
  }
  expect_refused(e, {"non-finite weights", a + " (element 1)", b + " (element 1)"});
}

TEST_F(ConvertExport, BadSafetensorsHeader) {
  const fs::path dir = base().write(scratch());
  auto bytes = read_file_bytes(dir / "tokenizer.safetensors");
  bytes[8] = '#';  // the header's opening brace
  write_file_atomic(dir / "tokenizer.safetensors", bytes);
  try {
    (void)convert::convert_export(dir);
    ADD_FAILURE() << "converted";
  } catch (const FormatError& err) {
    EXPECT_NE(std::string(err.what()).find("tokenizer.safetensors: header is not valid JSON"),
              std::string::npos)
        << err.what();
  }
}

TEST_F(ConvertExport, ModelJsonProblems) {
  Export e = base();
  e.doc["format_version"] = 2;
  expect_refused(e, {"export format version 2 is not supported (this converter reads version 1)"});
  e = base();
  e.doc["config"]["world_model"]["dim"] = 48;
  expect_refused(e, {"tokenizer.safetensors: was exported with another config than model.json's"});
  e = base();
  e.doc["world_model"]["variant"] = "occworld";
  expect_refused(e, {"variant 'occworld' and its flags disagree"});
  e = base();
  e.doc["config"]["tokenizer"].erase("num_groups");
  e.metadata["tokenizer"].erase("config");
  e.metadata["world_model"].erase("config");
  expect_refused(e, {"config.tokenizer: 'num_groups' is missing"});
  e = base();
  e.doc["tokenizer"]["file"] = "../tokenizer.safetensors";
  expect_refused(e, {"is not a plain file name"});
  e = base();
  e.metadata["world_model"]["part"] = "tokenizer";
  expect_refused(e, {"metadata part is 'tokenizer', expected 'world_model'"});
}

TEST_F(ConvertExport, BatchNormWithNegativeVarianceIsRefused) {
  Export e = base();
  auto& v = e.parts["world_model"]["encoder.layers.0.hsta.short.norm.running_var"].data;
  const float bad = -1.0f;
  std::memcpy(v.data() + 8, &bad, 4);
  e.rehash("world_model", "encoder.layers.0.hsta.short.norm.running_var");
  expect_refused(e, {"world_model.encoder.layers.0.hsta.short.norm: running_var[2] + eps"});
}

TEST_F(ConvertExport, TokenizerOnlyExport) {
  Export e = base();
  e.doc["world_model"] = nullptr;
  e.parts.erase("world_model");
  const fs::path dir = e.write(scratch());
  const auto bytes = convert::convert_export(dir);
  const ModelGraph g = load_model_from_memory(bytes);
  EXPECT_FALSE(g.has_world_model);
  EXPECT_EQ(g.info.name, "small-tokenizer");
  EXPECT_EQ(g.tokenizer.codebook.shape, (std::vector<std::int64_t>{512, 64}));
}

TEST_F(ConvertExport, ProvenanceOptionMustBeAnObject) {
  const fs::path dir = base().write(scratch());
  convert::ConvertOptions o;
  o.provenance_json = "[1]";
  EXPECT_THROW((void)convert::convert_export(dir, o), FormatError);
  o.provenance_json = R"({"metrics": {"miou": "high"}})";
  EXPECT_THROW((void)convert::convert_export(dir, o), FormatError);
  o.provenance_json = R"({"dataset": "mini", "metrics": {"miou": 40.5}})";
  const auto g = load_model_from_memory(convert::convert_export(dir, o));
  EXPECT_EQ(json::parse(g.info.provenance_json)["metrics"]["miou"], 40.5);
}

TEST_F(ConvertCli, RefusedExportWritesNothing) {
  Export e = base();
  e.erase("world_model", "head.proj.bias");
  const fs::path dir = e.write(scratch());
  const fs::path out = test::temp_path("refused.occwm");
  fs::remove(out);
  std::string log;
  EXPECT_EQ(test::run_cli("convert " + dir.string() + " -o " + out.string(), log), 1);
  EXPECT_NE(log.find("occwm: error: "), std::string::npos) << log;
  EXPECT_NE(log.find("missing world_model.head.proj.bias"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(out));
  for (const auto& entry : fs::directory_iterator(fs::temp_directory_path())) {
    EXPECT_EQ(entry.path().filename().string().find(".tmp-" + out.filename().string()),
              std::string::npos);
  }
}

}  // namespace
}  // namespace occwm
