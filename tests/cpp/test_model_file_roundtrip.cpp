// Round trip: reference export -> occwm convert (the fixture) -> loader. Every copied tensor must
// equal its export tensor bit for bit; every computed one must match a recomputation here; the
// graph must carry model.json's hyperparameters; conversion must be deterministic.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <map>
#include <set>

#include "occwm/convert/convert.h"
#include "occwm/convert/safetensors.h"
#include "occwm/error.h"
#include "occwm/file_io.h"
#include "occwm/model_file.h"
#include "test_model_file_helpers.h"

namespace occwm {
namespace {

namespace fs = std::filesystem;
using convert::SafetensorsFile;
using nlohmann::json;

struct ModelCase {
  std::string preset, variant;
  std::string id() const { return preset + "-" + variant; }
};

void PrintTo(const ModelCase& c, std::ostream* os) { *os << c.id(); }

std::vector<ModelCase> available_models() {
  std::vector<ModelCase> v = {
      {"small", "roboocc"}, {"small", "occworld"}, {"small", "ccsa-only"}, {"small", "hsta-only"}};
  if (OCCWM_TEST_MODELS_PAPER) v.push_back({"paper", "roboocc"});
  return v;
}

std::vector<float> floats(const SafetensorsFile& f, const std::string& name) {
  const auto it = f.tensors.find(name);
  if (it == f.tensors.end()) throw std::runtime_error("export has no " + name);
  const auto bytes = f.data(it->second);
  std::vector<float> v(bytes.size() / 4);
  std::memcpy(v.data(), bytes.data(), bytes.size());
  return v;
}

std::vector<float> file_floats(const std::vector<std::uint8_t>& file, const ModelTensorRecord& r) {
  std::vector<float> v(r.size / 4);
  std::memcpy(v.data(), file.data() + r.offset, r.size);
  return v;
}

// Close to a double-precision recomputation: the converter rounds the same value to float.
void expect_close(const std::vector<float>& got, const std::vector<double>& want,
                  const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  for (std::size_t i = 0; i < got.size(); ++i) {
    ASSERT_NEAR(got[i], want[i], 1e-6 * std::max(1.0, std::abs(want[i])))
        << what << " [" << i << "]";
  }
}

class RoundTrip : public ::testing::TestWithParam<ModelCase> {};

TEST_P(RoundTrip, EveryTensorMatchesTheExport) {
  const ModelCase c = GetParam();
  const auto bytes = test::file_bytes(test::model_path(c.id()));
  const ModelFile f = open_model_file(test::model_path(c.id()));
  const fs::path dir = test::export_dir(c.preset, c.variant);
  const SafetensorsFile tok = convert::read_safetensors(dir / "tokenizer.safetensors");
  const SafetensorsFile world = convert::read_safetensors(dir / "world_model.safetensors");
  const std::map<std::string, const SafetensorsFile*> parts = {{"tokenizer", &tok},
                                                               {"world_model", &world}};
  std::set<std::string> consumed;
  std::size_t copied = 0, computed = 0;
  for (const auto& r : f.layout.tensors) {
    EXPECT_EQ(r.offset % 64, 0u) << r.name;
    EXPECT_EQ(r.dtype, "f32") << r.name;
    const auto dot = r.name.find('.');
    const std::string part = r.name.substr(0, dot), name = r.name.substr(dot + 1);
    ASSERT_TRUE(parts.count(part)) << r.name;
    const SafetensorsFile& src = *parts.at(part);
    if (r.sources.empty()) {
      const auto it = src.tensors.find(name);
      ASSERT_NE(it, src.tensors.end()) << r.name;
      const auto want = src.data(it->second);
      ASSERT_EQ(r.size, want.size()) << r.name;
      EXPECT_EQ(std::memcmp(bytes.data() + r.offset, want.data(), want.size()), 0) << r.name;
      if (name.ends_with(".fuse.weight")) {  // the 1x1x1 conv, stored as (C, 2C)
        EXPECT_EQ(it->second.shape.size(), 5u);
        EXPECT_EQ(r.shape, (std::vector<std::int64_t>{it->second.shape[0], it->second.shape[1]}));
      } else {
        EXPECT_EQ(r.shape, it->second.shape) << r.name;
      }
      consumed.insert(r.name);
      ++copied;
      continue;
    }
    ++computed;
    for (const auto& s : r.sources) consumed.insert(s);
    const auto got = file_floats(bytes, r);
    if (name.ends_with(".norm.scale") || name.ends_with(".norm.shift")) {
      const std::string bn = name.substr(0, name.rfind('.'));
      const auto w = floats(src, bn + ".weight"), b = floats(src, bn + ".bias"),
                 m = floats(src, bn + ".running_mean"), v = floats(src, bn + ".running_var");
      std::vector<double> want(w.size());
      for (std::size_t i = 0; i < w.size(); ++i) {
        const double s = static_cast<double>(w[i]) / std::sqrt(static_cast<double>(v[i]) + 1e-5);
        want[i] =
            name.ends_with("scale") ? s : static_cast<double>(b[i]) - static_cast<double>(m[i]) * s;
      }
      expect_close(got, want, r.name);
    } else if (name == "codebook.code_norms") {
      const auto cb = floats(src, "codebook.embedding.weight");
      const std::size_t d = cb.size() / got.size();
      std::vector<double> want(got.size(), 0.0);
      for (std::size_t k = 0; k < got.size(); ++k) {
        for (std::size_t j = 0; j < d; ++j)
          want[k] += static_cast<double>(cb[k * d + j]) * static_cast<double>(cb[k * d + j]);
      }
      expect_close(got, want, r.name);
    } else if (name == "input_embed.token_table") {
      const auto cb = floats(tok, "codebook.embedding.weight");
      EXPECT_EQ(cb, floats(world, "input_embed.codebook"));
      const auto w = floats(world, "input_embed.proj.weight");
      const auto b = floats(world, "input_embed.proj.bias");
      const std::size_t ch = b.size(), d = w.size() / ch, k = cb.size() / d;
      ASSERT_EQ(r.shape, (std::vector<std::int64_t>{static_cast<std::int64_t>(k),
                                                    static_cast<std::int64_t>(ch)}));
      std::vector<double> want(k * ch);
      for (std::size_t i = 0; i < k; ++i) {
        for (std::size_t o = 0; o < ch; ++o) {
          double s = static_cast<double>(b[o]);
          for (std::size_t j = 0; j < d; ++j)
            s += static_cast<double>(w[o * d + j]) * static_cast<double>(cb[i * d + j]);
          want[i * ch + o] = s;
        }
      }
      expect_close(got, want, r.name);
    } else {
      ADD_FAILURE() << "unexpected computed tensor " << r.name;
    }
  }
  // Every export tensor was copied or consumed by a rewrite.
  for (const auto& [part, file] : parts) {
    for (const auto& [name, t] : file->tensors) {
      EXPECT_TRUE(consumed.count(part + "." + name)) << part << "." << name << " not in the file";
    }
  }
  EXPECT_EQ(copied + computed, f.layout.tensors.size());
  std::printf("%s: %zu tensors copied, %zu computed, %zu bytes\n", c.id().c_str(), copied, computed,
              bytes.size());
}

TEST_P(RoundTrip, GraphCarriesTheConfigAndPointsIntoTheFile) {
  const ModelCase c = GetParam();
  const ModelFile f = open_model_file(test::model_path(c.id()));
  const ModelGraph& g = f.graph;
  const auto doc =
      json::parse(test::file_bytes(test::export_dir(c.preset, c.variant) / "model.json"));
  const json& tc = doc["config"]["tokenizer"];
  const json& wc = doc["config"]["world_model"];
  EXPECT_EQ(g.info.preset, c.preset);
  EXPECT_EQ(g.info.name, c.id());
  EXPECT_EQ(g.info.format_major, kModelFormatMajor);
  EXPECT_EQ(g.info.classes.size(), 12u);
  EXPECT_EQ(g.info.classes[2].name, "floor");
  EXPECT_EQ(g.tokenizer.class_embed_dim, tc["class_embed_dim"].get<int>());
  EXPECT_EQ(g.tokenizer.decoder_voxel_dim, tc["decoder_voxel_dim"].get<int>());
  EXPECT_EQ(g.tokenizer.enc_conv_in.out, tc["channels"][0].get<int>());
  EXPECT_EQ(g.tokenizer.enc_down.out, tc["channels"][1].get<int>());
  EXPECT_EQ(g.tokenizer.enc_down.stride, 2);
  EXPECT_EQ(g.tokenizer.enc_res_full.size(), tc["num_res_blocks"].get<std::size_t>());
  EXPECT_EQ(g.tokenizer.dec_res_half.size(), tc["num_res_blocks"].get<std::size_t>());
  EXPECT_EQ(g.tokenizer.enc_conv_out.kernel, 1);
  EXPECT_EQ(g.tokenizer.enc_conv_out.pad, 0);
  EXPECT_EQ(g.tokenizer.enc_norm_out.eps, 1e-6f);
  ASSERT_TRUE(g.has_world_model);
  const WorldModelGraph& w = g.world;
  EXPECT_EQ(w.variant, c.variant);
  EXPECT_EQ(w.dim, wc["dim"].get<int>());
  EXPECT_EQ(w.encoder.size(), wc["enc_layers"].get<std::size_t>());
  EXPECT_EQ(w.middle.size(), wc["mid_blocks"].get<std::size_t>());
  EXPECT_EQ(w.decoder.size(), wc["dec_layers"].get<std::size_t>());
  EXPECT_EQ(w.attn_window, wc["attn_window"].get<int>());
  EXPECT_EQ(w.uses_hsta, doc["world_model"]["uses_hsta"].get<bool>());
  EXPECT_EQ(w.uses_ccsa, doc["world_model"]["uses_ccsa"].get<bool>());
  EXPECT_EQ(w.pose_encoding, "rel_cam_grid_9d_x2");
  EXPECT_EQ(f.metadata.max_history, w.attn_window);
  const int heads = wc["num_heads"].get<int>();
  for (const auto* stack : {&w.encoder, &w.decoder}) {
    for (const auto& l : *stack) {
      EXPECT_EQ(l.hsta.spatial, !w.uses_hsta);
      EXPECT_EQ(l.hsta.long_branch.conv1.kernel[0], w.uses_hsta ? 7 : 1);
      EXPECT_EQ(l.hsta.short_branch.conv1.kernel, (std::array<int, 3>{w.uses_hsta ? 3 : 1, 7, 7}));
      EXPECT_EQ(l.hsta.fuse.in, 2 * w.dim);
      EXPECT_EQ(l.temporal.pose_conditioned, w.uses_ccsa);
      const Attention& a = w.uses_ccsa ? l.temporal.ccsa.attn : l.temporal.temporal_attn.attn;
      EXPECT_EQ(a.heads, heads);
      EXPECT_EQ(a.head_dim * heads, w.dim);
      ASSERT_EQ(a.alibi_slopes.size(), static_cast<std::size_t>(heads));
      for (int h = 0; h < heads; ++h) {  // 2^(-8 (h+1) / H), exact powers of two here
        EXPECT_EQ(a.alibi_slopes[static_cast<std::size_t>(h)],
                  static_cast<float>(std::exp2(-8.0 * (h + 1) / heads)));
      }
      if (!w.uses_ccsa) {
        EXPECT_TRUE(l.temporal.temporal_attn.norm1.affine);
      }
    }
  }
  EXPECT_TRUE(w.head_norm.affine);
  EXPECT_EQ(w.head_proj.out, 512);
  EXPECT_EQ(w.token_table.shape, (std::vector<std::int64_t>{512, w.dim}));
  // Views point into the mapped file, 64-byte aligned, and name their tensors.
  const auto base = reinterpret_cast<std::uintptr_t>(g.tokenizer.class_embed.data) -
                    f.layout.tensors.front().offset;
  for (const TensorView* v : {&g.tokenizer.class_embed, &g.tokenizer.codebook,
                              &g.tokenizer.code_norms, &w.token_table, &w.head_proj.weight}) {
    EXPECT_EQ(reinterpret_cast<std::uintptr_t>(v->data) % 64, 0u) << v->name;
    bool found = false;
    for (const auto& r : f.layout.tensors) {
      if (r.name == v->name) {
        found = true;
        EXPECT_EQ(reinterpret_cast<std::uintptr_t>(v->data), base + r.offset) << v->name;
        EXPECT_EQ(v->shape, r.shape);
      }
    }
    EXPECT_TRUE(found) << v->name;
  }
}

TEST_P(RoundTrip, ConversionIsDeterministicAndMemoryLoadMatches) {
  const ModelCase c = GetParam();
  const auto file = test::file_bytes(test::model_path(c.id()));
  const auto again = convert::convert_export(test::export_dir(c.preset, c.variant));
  EXPECT_EQ(again, file) << "converting the same export twice gave different bytes";
  const ModelGraph a = load_model(test::model_path(c.id()));
  const ModelGraph b = load_model_from_memory(file);
  EXPECT_EQ(a.info.checksum, b.info.checksum);
  EXPECT_EQ(a.info.checksum, model_checksum(std::span(file).first(file.size() - 16)));
  EXPECT_NE(a.tokenizer.codebook.data, b.tokenizer.codebook.data);
  EXPECT_EQ(std::memcmp(a.world.token_table.data, b.world.token_table.data,
                        static_cast<std::size_t>(a.world.token_table.numel()) * 4),
            0);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(b.tokenizer.codebook.data) % 64, 0u);
}

INSTANTIATE_TEST_SUITE_P(Models, RoundTrip, ::testing::ValuesIn(available_models()),
                         [](const auto& p) {
                           std::string n = p.param.id();
                           for (char& ch : n) {
                             if (ch == '-') ch = '_';
                           }
                           return n;
                         });

// The graph outlives every other handle: storage keeps the mapping alive.
TEST(ModelFile, GraphOwnsItsStorage) {
  ModelGraph g;
  {
    ModelGraph tmp = load_model(test::model_path("small-roboocc"));
    g = std::move(tmp);
  }
  double s = 0;
  for (std::int64_t i = 0; i < g.world.head_proj.weight.numel(); ++i)
    s += static_cast<double>(g.world.head_proj.weight.data[i]);
  EXPECT_TRUE(std::isfinite(s));
  EXPECT_TRUE(g.storage != nullptr);
}

TEST(ConvertCli, DryRunWritesNothingAndOutputMustBeOccwm) {
  const fs::path out = test::temp_path("dry-run.occwm");
  fs::remove(out);
  std::string log;
  const std::string dir = test::export_dir("small", "roboocc").string();
  EXPECT_EQ(test::run_cli("convert " + dir + " -o " + out.string() + " --dry-run", log), 0) << log;
  EXPECT_NE(log.find("dry run"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_NE(test::run_cli("convert " + dir + " -o " + out.string() + ".bin", log), 0);
  EXPECT_NE(log.find("end in .occwm"), std::string::npos) << log;
}

TEST(ConvertCli, MetadataOptionsAndProvenanceMerge) {
  const fs::path tmp = test::temp_path("convert-meta");
  fs::create_directories(tmp);
  const fs::path prov = tmp / "prov.json";
  write_file_atomic(prov,
                    std::string(R"({"dataset": "mini", "split": "train", "command": "train.sh",
    "tokenizer_step": 4800, "world_step": 2560, "metrics": {"val_miou": 41.5, "val_iou": 60.25},
    "seed": 7})"));
  const fs::path out = tmp / "m.occwm";
  std::string log;
  const std::string dir = test::export_dir("small", "roboocc").string();
  ASSERT_EQ(test::run_cli("convert " + dir + " -o " + out.string() +
                              " --name my-model --description 'a test' --licence CC-BY-4.0"
                              " --provenance " +
                              prov.string(),
                          log),
            0)
      << log;
  const ModelGraph g = load_model(out);
  EXPECT_EQ(g.info.name, "my-model");
  EXPECT_EQ(g.info.description, "a test");
  EXPECT_EQ(g.info.licence, "CC-BY-4.0");
  const json p = json::parse(g.info.provenance_json);
  EXPECT_EQ(p["dataset"], "mini");
  EXPECT_EQ(p["seed"], 7);                    // the option's keys win
  EXPECT_EQ(p["generator"], "occwm.golden");  // model.json's are kept
  ASSERT_EQ(test::run_cli("inspect --json " + out.string(), log), 0) << log;
  const json j = json::parse(log);
  EXPECT_EQ(j["name"], "my-model");
  EXPECT_EQ(j["provenance"]["metrics"]["val_miou"], 41.5);
  EXPECT_GT(j["parameters"]["total"].get<long>(), 1000000);
  ASSERT_EQ(test::run_cli("inspect " + out.string(), log), 0) << log;
  EXPECT_NE(log.find("checksum"), std::string::npos);
  EXPECT_NE(log.find("world_model.encoder[0].hsta"), std::string::npos) << log;
  fs::remove_all(tmp);
}

}  // namespace
}  // namespace occwm
