// Malformed model files: each must be refused with a FormatError that says what is wrong and
// where; none may crash (this suite also runs under ASan/UBSan). Damaged files are made from a
// real converted model: raw byte edits, or edits of its FlatBuffer decoded to JSON by
// flatbuffers' own parser (test_model_file_helpers.h) and rebuilt with a valid trailer.
#include <gtest/gtest.h>

#include <flatbuffers/flatbuffers.h>

#include <cstring>
#include <random>
#include <string>

#include "occwm/error.h"
#include "occwm/model_file.h"
#include "occwm_generated.h"
#include "test_model_file_helpers.h"
#include "test_sanitizers.h"

namespace occwm {
namespace {

namespace fs = std::filesystem;
using Bytes = std::vector<std::uint8_t>;

// Each flip costs a copy and a checksum of the 5 MB model: fewer under the sanitizers.
#if defined(OCCWM_TEST_ASAN)
constexpr int kFlips = 400;
#else
constexpr int kFlips = 3000;
#endif

const Bytes& base_file() {
  static const Bytes b = test::file_bytes(test::model_path("small-roboocc"));
  return b;
}

// The loader's message for `bytes`, or "" when it loads.
std::string refusal(const Bytes& bytes) { return test::load_refusal(bytes); }

void expect_refused(const Bytes& bytes, const std::string& needle) {
  const std::string msg = refusal(bytes);
  ASSERT_FALSE(msg.empty()) << "loaded, expected a refusal mentioning \"" << needle << "\"";
  EXPECT_NE(msg.find(needle), std::string::npos) << msg;
  EXPECT_EQ(msg.rfind("<memory>: ", 0), 0u) << msg;
}

test::ModelFileEditor editor() { return test::ModelFileEditor(base_file()); }

std::uint64_t weights_offset(const Bytes& b) {
  return fbs::model::GetModel(b.data())->weights_offset();
}

TEST(ModelFileMalformed, EditorRoundTripLoads) {
  const Bytes rebuilt = editor().build();
  EXPECT_EQ(refusal(rebuilt), "");
  EXPECT_EQ(rebuilt.size(), base_file().size());
}

TEST(ModelFileMalformed, TruncatedAnywhere) {
  const Bytes& b = base_file();
  const std::size_t w = weights_offset(b);
  std::vector<std::size_t> cuts = {0,
                                   1,
                                   4,
                                   7,
                                   8,
                                   12,
                                   16,
                                   23,
                                   24,
                                   100,
                                   w - 1,
                                   w,
                                   w + 1,
                                   b.size() / 2,
                                   b.size() - 17,
                                   b.size() - 16,
                                   b.size() - 9,
                                   b.size() - 8,
                                   b.size() - 1};
  for (std::size_t at = 31; at < w; at += 997) cuts.push_back(at);
  for (std::size_t at = w + 4093; at < b.size(); at += 262147) cuts.push_back(at);
  for (std::size_t n : cuts) {
    SCOPED_TRACE("truncated to " + std::to_string(n) + " bytes");
    const Bytes t(b.begin(), b.begin() + static_cast<std::ptrdiff_t>(n));
    const std::string msg = refusal(t);
    EXPECT_FALSE(msg.empty());
  }
  expect_refused(Bytes(b.begin(), b.begin() + 20), "truncated");
  expect_refused(Bytes(b.begin(), b.end() - 1), "trailer");
}

TEST(ModelFileMalformed, BitFlipsAreRefusedByTheChecksum) {
  Bytes f = base_file();
  std::mt19937_64 rng(7);
  for (int i = 0; i < kFlips / 20; ++i) {
    const std::size_t at = rng() % f.size();
    const auto bit = static_cast<std::uint8_t>(1u << (rng() % 8));
    f[at] ^= bit;
    EXPECT_FALSE(refusal(f).empty()) << "bit flip at byte " << at;
    f[at] ^= bit;
  }
  f[weights_offset(f) + 1000] ^= 0x10;
  expect_refused(f, "checksum mismatch");
}

// With the checksum recomputed, a flip must be caught by the structural checks or be
// harmless (e.g. a weight value); never a crash or an out-of-bounds read.
TEST(ModelFileMalformed, ResealedBitFlipsNeverCrash) {
  Bytes f = base_file();
  const std::size_t w = weights_offset(f);
  std::mt19937_64 rng(11);
  int refused = 0, loaded = 0;
  for (int i = 0; i < kFlips; ++i) {
    // Mostly the FlatBuffer, where a flip changes structure; some in the weights.
    const std::size_t at = i % 8 != 0 ? rng() % w : w + rng() % (f.size() - w - 16);
    const auto bit = static_cast<std::uint8_t>(1u << (rng() % 8));
    f[at] ^= bit;
    test::reseal(f);
    (refusal(f).empty() ? loaded : refused)++;
    f[at] ^= bit;
  }
  std::printf("resealed flips: %d refused, %d loaded\n", refused, loaded);
  EXPECT_GT(refused, 0);
}

TEST(ModelFileMalformed, WrongIdentifier) {
  Bytes f = base_file();
  std::memcpy(f.data() + 4, "OCSQ", 4);
  expect_refused(f, "file identifier is not \"OCWM\"");
  expect_refused(Bytes(64, 0), "file identifier");
}

TEST(ModelFileMalformed, NewerMajorVersionNamesBothVersions) {
  auto e = editor();
  e.root["version_major"] = 2;
  e.root["version_minor"] = 3;
  expect_refused(e.build(), "model format version 2.3 is newer than this reader (1." +
                                std::to_string(kModelFormatMinor) + ")");
  e.root["version_major"] = 0;
  expect_refused(e.build(), "missing model format version");
  // A newer minor version is readable (a file without a geometry head).
  e.root["version_major"] = 1;
  e.root["version_minor"] = 9;
  EXPECT_EQ(refusal(e.build()), "");
}

TEST(ModelFileMalformed, OversizedDimensions) {
  auto e = editor();
  e.root["tensors"][0]["shape"] = {std::int64_t{1} << 40};
  expect_refused(e.build(), "dimension 0 = 1099511627776 is outside");
  e = editor();
  e.root["tensors"][0]["shape"] = {1 << 30, 1 << 30, 1 << 30};
  expect_refused(e.build(), "needs more bytes than the weight region holds");
  e = editor();
  e.root["tensors"][0]["shape"] = {1, 1, 1, 1, 1, 1, 1};
  expect_refused(e.build(), "7 dimensions");
  e = editor();
  e.root["tensors"][0]["shape"] = {13, 0};
  expect_refused(e.build(), "dimension 1 = 0");
  e = editor();
  e.root["tokenizer"]["grid"] = {2000, 60, 36};
  expect_refused(e.build(), "tokenizer: grid = 2000 is outside 1..1024");
}

TEST(ModelFileMalformed, MisalignedOrOutOfRangeBuffers) {
  auto e = editor();
  e.root["buffers"][3]["offset"] = e.root["buffers"][3]["offset"].get<std::uint64_t>() + 4;
  expect_refused(e.build(), "buffer 3: offset");
  e = editor();
  e.root["buffers"][5]["offset"] = e.weights.size() + 64;
  expect_refused(e.build(), "buffer 5: [");
  e = editor();
  e.root["buffers"][2]["offset"] = e.root["buffers"][1]["offset"];
  expect_refused(e.build(), "buffer 2: starts at");
  e = editor();
  e.root["tensors"][4]["buffer"] = 100000;
  expect_refused(e.build(), "buffer index 100000 is out of range");
  e = editor();
  e.root["tensors"][4]["buffer"] = 3;
  expect_refused(e.build(), "tensor 4 (");
  // The weight region itself: not aligned, not where the file says, or with stray bytes.
  Bytes f = editor().build();
  auto* root = flatbuffers::GetMutableRoot<flatbuffers::Table>(f.data());
  ASSERT_TRUE(root->SetField<std::uint64_t>(fbs::model::Model::VT_WEIGHTS_OFFSET,
                                            weights_offset(f) + 8, 0));
  test::reseal(f);
  expect_refused(f, "not 64-byte aligned");
  f = editor().build();
  root = flatbuffers::GetMutableRoot<flatbuffers::Table>(f.data());
  ASSERT_TRUE(root->SetField<std::uint64_t>(fbs::model::Model::VT_WEIGHTS_OFFSET, 64, 0));
  test::reseal(f);
  expect_refused(f, "weight region");
  f = editor().build();
  f.insert(f.end() - 16, 64, 0);
  test::reseal(f);
  expect_refused(f, "unexpected bytes between the weight region and the trailer");
}

// Found by fuzz_model: the FlatBuffers Verifier accepts a vector of 8-byte elements at a
// 4-byte aligned address; reading it would be a misaligned load. Here tensor 0's shape offset
// is moved by 4 bytes, so that the vector's elements start 4 bytes off an 8-byte boundary.
TEST(ModelFileMalformed, MisalignedShapeVector) {
  Bytes f = base_file();
  const auto* t = fbs::model::GetModel(f.data())->tensors()->Get(0);
  const auto* field =
      reinterpret_cast<const flatbuffers::Table*>(t)->GetAddressOf(fbs::model::Tensor::VT_SHAPE);
  ASSERT_NE(field, nullptr);
  const auto at = static_cast<std::size_t>(field - f.data());
  std::uint32_t rel = 0;
  std::memcpy(&rel, f.data() + at, 4);
  rel += 4;
  std::memcpy(f.data() + at, &rel, 4);
  test::reseal(f);
  expect_refused(f, "tensor 0 ('tokenizer.class_embed.embedding.weight'): shape at offset");
  expect_refused(f, "is not 8-byte aligned");
}

TEST(ModelFileMalformed, MissingBlocksAndTensors) {
  auto e = editor();
  e.root["tokenizer"].erase("enc_down");
  expect_refused(e.build(), "tokenizer.enc_down: block is missing");
  e = editor();
  e.root.erase("tokenizer");
  expect_refused(e.build(), "tokenizer: block is missing");
  e = editor();
  e.root.erase("metadata");
  expect_refused(e.build(), "metadata is missing");
  e = editor();
  e.root["world_model"]["encoder"][1]["hsta"]["short_branch"].erase("conv2");
  expect_refused(e.build(), "world_model.encoder[1].hsta.short.conv2: block is missing");
  e = editor();
  e.root["world_model"]["head_proj"].erase("bias");
  expect_refused(e.build(), "world_model.head_proj: tensor bias is missing");
  e = editor();
  e.root["tokenizer"]["classifier"]["weight"] = 99999;
  expect_refused(e.build(), "tensor weight refers to tensor 99999");
  e = editor();
  e.root["world_model"]["encoder"][0].erase("temporal");
  e.root["world_model"]["encoder"][0].erase("temporal_type");
  expect_refused(e.build(), "world_model.encoder[0]: temporal block is not the variant's CCSA");
  e = editor();
  e.root.erase("tensors");
  expect_refused(e.build(), "tensor table is missing");
}

TEST(ModelFileMalformed, ShapeAndHyperparameterMismatches) {
  auto e = editor();
  const int conv_in = e.tensor_index("tokenizer.encoder.conv_in.weight");
  e.root["tensors"][conv_in]["shape"] = {144, 32, 3, 3};
  expect_refused(e.build(),
                 "tokenizer.enc_conv_in: tensor weight ('tokenizer.encoder.conv_in.weight') has "
                 "shape [144, 32, 3, 3], expected [32, 144, 3, 3]");
  e = editor();
  e.root["tokenizer"]["enc_conv_in"]["out_channels"] = 33;
  expect_refused(e.build(),
                 "tokenizer.enc_conv_in: tensor weight ('tokenizer.encoder.conv_in.weight') "
                 "has shape [32, 144, 3, 3], expected [33, 144, 3, 3]");
  e = editor();
  e.root["tokenizer"]["enc_conv_in"]["out_channels"] = 33;
  e.root["tensors"][conv_in]["shape"] = {33, 144, 3, 3};
  e.root["tensors"][conv_in + 1]["shape"] = {33};
  expect_refused(e.build(), "shape [33, 144, 3, 3] x f32 is 171072 bytes, its buffer holds 165888");
  e = editor();
  e.root["tokenizer"]["enc_conv_in"]["kernel"] = 4;
  expect_refused(e.build(), "kernel = 4 is not odd");
  e = editor();
  e.root["world_model"]["num_heads"] = 3;
  expect_refused(e.build(), "dim = 32 is not a multiple of num_heads = 3");
  e = editor();
  e.root["world_model"]["encoder"][0]["temporal"]["attn"]["head_dim"] = 8;
  expect_refused(e.build(), "head_dim = 8, expected 16");
  e = editor();
  auto layers = e.root["world_model"]["encoder"];
  for (int i = 0; i < 63; ++i) e.root["world_model"]["encoder"].push_back(layers[0]);
  expect_refused(e.build(), "layer count = 65 is outside 1..64");
  e = editor();
  e.root["world_model"]["encoder"][0]["hsta"]["long_branch"]["conv1"]["kernel"] = {7, 2, 1};
  expect_refused(e.build(), "spatial kernel is not odd");
  e = editor();
  e.root["world_model"]["variant"] = "occworld";
  expect_refused(e.build(), "disagree with variant \"occworld\"");
  e = editor();
  e.root["world_model"]["norm_eps"] = -1.0;
  expect_refused(e.build(), "norm_eps = -1");
  e = editor();
  e.root["metadata"]["classes"].erase(11);
  expect_refused(e.build(), "class table must have 12 entries");
  e = editor();
  e.root["metadata"]["max_history"] = 5;
  expect_refused(e.build(), "max_history 5 differs from the world model's attention window 16");
}

TEST(ModelFileMalformed, NamesTypesAndUse) {
  auto e = editor();
  e.root["tensors"][1]["name"] = e.root["tensors"][0]["name"];
  expect_refused(e.build(),
                 "tensor 1 ('tokenizer.class_embed.embedding.weight'): name is not unique");
  e = editor();
  e.root["tensors"][0]["dtype"] = "F16";
  expect_refused(e.build(), "x f16 is 104 bytes, its buffer holds 208");
  e = editor();
  e.root["tokenizer"]["enc_conv_in"]["bias"] = e.root["tokenizer"]["dec_conv_out"]["bias"];
  expect_refused(e.build(),
                 "tokenizer.enc_conv_in: tensor bias ('tokenizer.decoder.conv_out.bias') "
                 "has shape [144], expected [32]");
  e = editor();
  e.root["world_model"]["head_norm"]["weight"] = e.root["world_model"]["head_norm"]["bias"];
  expect_refused(e.build(), "is already used by another block");
  // A tensor no block refers to.
  e = editor();
  const auto n = e.root["tensors"].size();
  e.root["buffers"].push_back({{"offset", e.weights.size()}, {"size", 64}});
  e.weights.resize(e.weights.size() + 64, 0);
  e.root["tensors"].push_back({{"name", "stray"}, {"shape", {16}}, {"buffer", n}});
  expect_refused(e.build(), "('stray') is not used by any block");
  // Quantisation fields on a float tensor.
  e = editor();
  e.root["tensors"][2]["quant_axis"] = 0;
  expect_refused(e.build(), "quantisation fields are set on a f32 tensor");
}

TEST(ModelFileMalformed, FilesOnDisk) {
  EXPECT_THROW((void)load_model("/nonexistent/x.occwm"), IoError);
  EXPECT_THROW((void)load_model(fs::temp_directory_path()), IoError);
  const fs::path empty = test::temp_path("empty.occwm");
  {
    std::FILE* f = std::fopen(empty.c_str(), "wb");
    std::fclose(f);
  }
  try {
    (void)load_model(empty);
    ADD_FAILURE() << "empty file loaded";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find(empty.string() + ": truncated"), std::string::npos);
  }
  fs::remove(empty);
}

// Every command that meets a refused file exits non-zero with the problem on stderr.
TEST(ModelFileMalformed, CliRefusesDamagedFiles) {
  Bytes f = base_file();
  f[weights_offset(f) + 7] ^= 1;
  const fs::path p = test::temp_path("damaged.occwm");
  {
    std::FILE* out = std::fopen(p.c_str(), "wb");
    std::fwrite(f.data(), 1, f.size(), out);
    std::fclose(out);
  }
  std::string log;
  EXPECT_EQ(test::run_cli("inspect " + p.string(), log), 1);
  EXPECT_NE(log.find("occwm: error: " + p.string() + ": checksum mismatch"), std::string::npos)
      << log;
  EXPECT_EQ(test::run_cli("inspect --json " + p.string(), log), 1);
  fs::remove(p);
}

}  // namespace
}  // namespace occwm
