// Parity with the PyTorch reference golden vectors (tests/golden), block by block, the way
// docs/export-format.md "How to compare" prescribes: floats max|rt - golden| / max|golden| <=
// 1e-4 per stored tensor, integers exactly away from the stored near ties.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "engine/pose.h"
#include "occwm/model_graph.h"
#include "occwm/session.h"
#include "test_golden_model.h"
#include "test_parity_util.h"

namespace occwm::testing {
namespace {

constexpr double kRtol = 1e-4;
constexpr int kFrames = 4;

// The model under test: rebuilt in memory from the golden weight generator, or (the
// test_parity_file build) loaded from the converted golden-weight model files of the model file
// fixture, which checks loader + converter + runtime end to end.
std::shared_ptr<const Model> make_model(const std::string& preset, const std::string& variant) {
#if defined(OCCWM_PARITY_FROM_FILE)
  const std::filesystem::path file =
      std::filesystem::path(OCCWM_TEST_MODELS_DIR) / (preset + "-" + variant + ".occwm");
  if (!std::filesystem::exists(file)) return nullptr;
  return Model::load(file);
#else
  return Model::from_graph(golden_graph(preset, variant).graph);
#endif
}

#if defined(OCCWM_PARITY_FROM_FILE)
#define OCCWM_PARITY_SUITE ParityModelFile
#else
#define OCCWM_PARITY_SUITE Parity
#endif

#define OCCWM_MODEL_OR_SKIP(var, preset, variant) \
  const auto var = make_model(preset, variant);   \
  if (!var) GTEST_SKIP() << "no test model " << preset << "-" << variant

const StFile& inputs() {
  static const StFile f = read_safetensors(golden_dir() / "inputs.safetensors");
  return f;
}

const StFile& reference(const std::string& preset) {
  static std::map<std::string, StFile> cache;
  auto it = cache.find(preset);
  if (it == cache.end())
    it =
        cache.emplace(preset, read_safetensors(golden_dir() / preset / "golden.safetensors")).first;
  return it->second;
}

FramePose pose(int t) {
  const auto cam = inputs().at("cam_to_world").values();
  const auto grid = inputs().at("grid_to_world").values();
  FramePose p;
  for (int i = 0; i < 16; ++i) {
    p.cam_to_world[i] = cam[t * 16 + i];
    p.grid_to_world[i] = grid[t * 16 + i];
  }
  return p;
}

std::vector<std::int32_t> frame_ints(const StTensor& t, int frame, int per_frame) {
  const auto all = t.ints();
  return {all.begin() + frame * per_frame, all.begin() + (frame + 1) * per_frame};
}

std::vector<double> frame_values(const StTensor& t, int frame, int per_frame) {
  const auto all = t.values();
  return {all.begin() + frame * per_frame, all.begin() + (frame + 1) * per_frame};
}

// Collects the relative error of every compared tensor and prints them.
class Report {
 public:
  explicit Report(std::string title) : title_(std::move(title)) {}
  ~Report() {
    std::printf("[parity] %s: %zu tensors, worst %.3g (%s)\n", title_.c_str(), errs_.size(), worst_,
                worst_name_.c_str());
  }
  void check(const std::string& name, const std::vector<double>& got,
             const std::vector<double>& ref) {
    const double e = relative_error(got, ref);
    errs_.emplace_back(name, e);
    if (e > worst_ || worst_name_.empty()) {
      worst_ = e;
      worst_name_ = name;
    }
    EXPECT_LE(e, kRtol) << title_ << ": " << name << " (sizes " << got.size() << " vs "
                        << ref.size() << ")";
  }
  void print_all() const {
    for (const auto& [n, e] : errs_) std::printf("[parity]   %-48s %.3g\n", n.c_str(), e);
  }

 private:
  std::string title_;
  std::vector<std::pair<std::string, double>> errs_;
  double worst_ = 0.0;
  std::string worst_name_;
};

// Class logits [voxel][12] of one frame as a Captured map (60, 60, 36 * 12), channel z*12 + k.
Captured logits_map(const std::vector<float>& logits, int gx, int gy, int gz, int classes) {
  Captured c{gx, gy, gz * classes, logits};
  return c;
}

struct Agreement {
  long same = 0, total = 0, mismatch_away_from_ties = 0;
  [[nodiscard]] double rate() const {
    return total ? static_cast<double>(same) / static_cast<double>(total) : 1.0;
  }
};

Agreement compare_ints(const std::vector<std::int32_t>& got, const std::vector<std::int32_t>& ref,
                       const std::vector<double>& margin, double tie) {
  Agreement a;
  for (size_t i = 0; i < ref.size(); ++i) {
    ++a.total;
    if (got[i] == ref[i])
      ++a.same;
    else if (margin.empty() || margin[i] > tie)
      ++a.mismatch_away_from_ties;
  }
  return a;
}

void run_tokenizer(const std::string& preset, KernelIsa isa, int threads) {
  OCCWM_MODEL_OR_SKIP(model, preset, "roboocc");
  Session s(model, {threads, 1, isa});
  Recorder rec;
  s.set_trace(&rec);
  const StFile& ref = reference(preset);
  const auto labels = inputs().at("labels").values();
  const int v = model->voxel_count(), cells = model->token_count();
  const int classes = model->num_classes();
  Report rep(preset + " tokenizer (" + kernel_isa_name(s.isa()) + ", " + std::to_string(threads) +
             " thread(s))");

  // encoder + nearest code
  Agreement tok;
  for (int t = 0; t < kFrames; ++t) {
    std::vector<std::uint8_t> lab(v);
    for (int i = 0; i < v; ++i) lab[i] = static_cast<std::uint8_t>(labels[t * v + i]);
    std::vector<std::int32_t> tokens(cells);
    rec.tokenizer_frame = t;
    ASSERT_TRUE(s.encode(lab, tokens)) << "encode";
    const Agreement a =
        compare_ints(tokens, frame_ints(ref.at("tokenizer.tokens"), t, cells),
                     frame_values(ref.at("tokenizer.token_margin"), t, cells), 1e-3);
    tok.same += a.same;
    tok.total += a.total;
    tok.mismatch_away_from_ties += a.mismatch_away_from_ties;
  }
  EXPECT_EQ(tok.mismatch_away_from_ties, 0);
  std::printf("[parity] %s tokenizer tokens: %.4f%% agree (%ld of %ld)\n", preset.c_str(),
              100.0 * tok.rate(), tok.same, tok.total);
  EXPECT_GE(tok.rate(), 0.999);

  // decoder on the golden tokens
  const auto& tg = model->graph().tokenizer;
  std::vector<Captured> class_logits;
  long cls_same = 0, cls_total = 0;
  for (int t = 0; t < kFrames; ++t) {
    const auto tokens = frame_ints(ref.at("tokenizer.tokens"), t, cells);
    std::vector<std::uint8_t> out(v);
    std::vector<float> logits(static_cast<size_t>(v) * classes);
    rec.tokenizer_frame = t;
    ASSERT_TRUE(s.decode(tokens, out, {}, logits));
    class_logits.push_back(logits_map(logits, tg.grid[0], tg.grid[1], tg.grid[2], classes));
    // histogram vs golden (every differing voxel is a near tie)
    const auto hist = frame_ints(ref.at("tokenizer.recon.class_histogram"), t, classes);
    const auto ties = ref.at("tokenizer.recon.near_tie_voxels").ints();
    long frame_ties = 0;
    for (size_t i = 0; i < ties.size(); i += 2) frame_ties += ties[i] == t;
    std::vector<long> mine(classes, 0);
    for (auto c : out) ++mine[c];
    long diff = 0;
    for (int k = 0; k < classes; ++k) diff += std::abs(mine[k] - hist[k]);
    EXPECT_LE(diff, 2 * frame_ties) << "class histogram of frame " << t;
    if (t == 0) {
      const auto want = ref.at("tokenizer.recon.classes_frame0").ints();
      std::set<int> tie0;
      for (size_t i = 0; i < ties.size(); i += 2)
        if (ties[i] == 0) tie0.insert(ties[i + 1]);
      long bad = 0;
      for (int i = 0; i < v; ++i) {
        ++cls_total;
        if (out[i] == want[i])
          ++cls_same;
        else if (!tie0.count(i))
          ++bad;
      }
      EXPECT_EQ(bad, 0) << "recon classes of frame 0 differ away from near ties";
    }
  }
  std::printf("[parity] %s tokenizer recon classes frame 0: %.4f%% agree\n", preset.c_str(),
              100.0 * static_cast<double>(cls_same) / static_cast<double>(cls_total));

  const auto c30 = inputs().at("probe_cells_30").ints();
  const auto c60 = inputs().at("probe_cells_60").ints();
  for (const auto& [key, tensor] : ref.tensors) {
    const std::string pre = "tokenizer.";
    const bool is_probe = key.size() > 6 && key.compare(key.size() - 6, 6, ".probe") == 0;
    const bool is_stats = key.size() > 6 && key.compare(key.size() - 6, 6, ".stats") == 0;
    if (key.rfind(pre, 0) != 0 || (!is_probe && !is_stats)) continue;
    const std::string block = key.substr(pre.size(), key.size() - pre.size() - 6);
    std::vector<double> got;
    if (block == "decoder") {  // class logits: probe (1, 12, 9, Z), stats over X, Y, Z
      const int gz = tg.grid[2];
      if (is_probe) {
        for (int k = 0; k < classes; ++k)
          for (size_t p = 0; p < c60.size() / 2; ++p)
            for (int z = 0; z < gz; ++z)
              got.push_back(class_logits[0].at(c60[2 * p], c60[2 * p + 1], z * classes + k));
      } else {
        for (int t = 0; t < kFrames; ++t)
          for (int k = 0; k < classes; ++k) {
            double sum = 0.0, sq = 0.0;
            const Captured& c = class_logits[t];
            for (int x = 0; x < c.h; ++x)
              for (int y = 0; y < c.w; ++y)
                for (int z = 0; z < gz; ++z) {
                  const double val = c.at(x, y, z * classes + k);
                  sum += val;
                  sq += val * val;
                }
            const double n = static_cast<double>(c.h) * c.w * gz;
            got.push_back(sum / n);
            got.push_back(std::sqrt(sq / n));
          }
      }
    } else {
      ASSERT_TRUE(rec.has(block, 0)) << "no trace of " << block;
      if (is_probe) {
        const Captured& c = rec.get(block, 0);
        got = probe(c, c.h == tg.grid[0] ? c60 : c30);
      } else {
        for (int t = 0; t < kFrames; ++t) append(got, stats(rec.get(block, t)));
      }
    }
    rep.check(key, got, tensor.values());
  }
  rep.print_all();
}

struct WorldRun {
  Recorder rec;
  std::vector<std::int32_t> tokens;  // rollout forecasts, 3 frames
};

void run_world(const std::string& preset, const std::string& variant, KernelIsa isa, int threads,
               WorldRun& r) {
  OCCWM_MODEL_OR_SKIP(model, preset, variant);
  Session s(model, {threads, 0, isa});
  s.set_trace(&r.rec);
  const StFile& ref = reference(preset);
  const int cells = model->token_count();
  for (int t = 0; t < kFrames; ++t) {
    const auto tokens = frame_ints(ref.at("tokenizer.tokens"), t, cells);
    ASSERT_TRUE(s.observe_tokens(tokens, pose(t)));
  }
  const std::vector<FramePose> future = {pose(4), pose(5), pose(6)};
  r.tokens.assign(static_cast<size_t>(3) * cells, -1);
  ForecastBuffers out;
  out.tokens = r.tokens;
  ASSERT_TRUE(s.rollout(future, out));
}

std::vector<std::int32_t> argmax_cells(const Captured& logits) {
  std::vector<std::int32_t> out(static_cast<size_t>(logits.h) * logits.w);
  for (size_t i = 0; i < out.size(); ++i) {
    const float* row = logits.v.data() + i * logits.c;
    out[i] = static_cast<std::int32_t>(std::max_element(row, row + logits.c) - row);
  }
  return out;
}

void run_world_parity(const std::string& preset, KernelIsa isa, int threads) {
  WorldRun r;
  run_world(preset, "roboocc", isa, threads, r);
  if (::testing::Test::HasFatalFailure() || ::testing::Test::IsSkipped()) return;
  const StFile& ref = reference(preset);
  const auto c30 = inputs().at("probe_cells_30").ints();
  const int cells = static_cast<int>(c30.size() ? 900 : 0);
  Report rep(preset + " world (" + std::to_string(threads) + " thread(s))");
  for (const auto& [key, tensor] : ref.tensors) {
    const std::string pre = "world.";
    if (key.rfind(pre, 0) != 0) continue;
    const bool is_probe = key.size() > 6 && key.compare(key.size() - 6, 6, ".probe") == 0;
    const bool is_stats = key.size() > 6 && key.compare(key.size() - 6, 6, ".stats") == 0;
    std::string block = key.substr(pre.size(), key.size() - pre.size() - 6);
    std::vector<double> got;
    if (key == "world.encoder.layers.0.ccsa.conditions") {
      for (int t = 0; t < kFrames; ++t) {
        const Captured& c = r.rec.get("encoder.layers.0.ccsa.conditions", t);
        for (float x : c.v) got.push_back(static_cast<double>(x));
      }
    } else if (block == "ar.logits") {
      if (is_probe)
        got = probe(r.rec.get("logits", kFrames + 1), c30);
      else
        for (int f = kFrames; f < kFrames + 2; ++f) append(got, stats(r.rec.get("logits", f)));
    } else if (is_probe || is_stats) {
      if (block.rfind("forecast", 0) == 0) continue;
      ASSERT_TRUE(r.rec.has(block, 0)) << "no trace of " << block;
      if (is_probe) {
        append(got, probe(r.rec.get(block, 0), c30));
        append(got, probe(r.rec.get(block, kFrames - 1), c30));
      } else {
        for (int t = 0; t < kFrames; ++t) append(got, stats(r.rec.get(block, t)));
      }
    } else {
      continue;
    }
    rep.check(key, got, tensor.values());
  }
  rep.print_all();
  // forecast tokens: teacher-forced frames 0..3 and the two autoregressive steps
  std::vector<std::int32_t> pred;
  for (int t = 0; t < kFrames; ++t) {
    const auto a = argmax_cells(r.rec.get("logits", t));
    pred.insert(pred.end(), a.begin(), a.end());
  }
  EXPECT_EQ(std::vector<std::int32_t>(pred.end() - cells, pred.end()),
            std::vector<std::int32_t>(r.tokens.begin(), r.tokens.begin() + cells))
      << "rollout step 0 must return the forecast of the last observed frame";
  const Agreement a = compare_ints(pred, ref.at("world.pred_tokens").ints(),
                                   ref.at("world.logit_margin").values(), 1e-4);
  const Agreement ar = compare_ints(
      std::vector<std::int32_t>(r.tokens.begin() + cells, r.tokens.end()),
      ref.at("world.ar.pred_tokens").ints(), ref.at("world.ar.logit_margin").values(), 1e-4);
  std::printf("[parity] %s world pred_tokens %.4f%% agree, ar.pred_tokens %.4f%% agree\n",
              preset.c_str(), 100.0 * a.rate(), 100.0 * ar.rate());
  EXPECT_EQ(a.mismatch_away_from_ties, 0);
  EXPECT_EQ(ar.mismatch_away_from_ties, 0);
  EXPECT_GE(a.rate(), 0.999);
  EXPECT_GE(ar.rate(), 0.999);
}

#if !defined(OCCWM_PARITY_FROM_FILE)
TEST(GoldenModel, GeneratedWeightsMatchModelJsonHashes) {
  for (const char* variant : {"roboocc", "ccsa-only", "hsta-only", "occworld"}) {
    const GoldenGraph g = golden_graph("small", variant);
    EXPECT_GT(g.checked, 200);
    EXPECT_TRUE(g.sha_mismatches.empty()) << variant << ": " << g.sha_mismatches.front();
  }
  const GoldenGraph p = golden_graph("paper");
  EXPECT_TRUE(p.sha_mismatches.empty());
}

TEST(PoseEncoding, MatchesGoldenPoseEncoding) {
  const auto want = inputs().at("pose_encoding").values();
  for (int t = 0; t < 6; ++t) {
    float enc[engine::kPoseDim];
    engine::encode_pose(pose(t), pose(t + 1), enc);
    for (int i = 0; i < engine::kPoseDim; ++i)
      EXPECT_NEAR(enc[i], want[t * 18 + i], 1e-7) << "frame " << t << " field " << i;
  }
}
#endif

TEST(OCCWM_PARITY_SUITE, SmallTokenizer) { run_tokenizer("small", KernelIsa::kAuto, 2); }
TEST(OCCWM_PARITY_SUITE, SmallTokenizerPortableKernels) {
  run_tokenizer("small", KernelIsa::kPortable, 1);
}
TEST(OCCWM_PARITY_SUITE, SmallWorld) { run_world_parity("small", KernelIsa::kAuto, 2); }
TEST(OCCWM_PARITY_SUITE, SmallWorldPortableKernels) {
  run_world_parity("small", KernelIsa::kPortable, 1);
}
TEST(OCCWM_PARITY_SUITE, PaperTokenizer) { run_tokenizer("paper", KernelIsa::kAuto, 2); }
TEST(OCCWM_PARITY_SUITE, PaperWorld) { run_world_parity("paper", KernelIsa::kAuto, 2); }

TEST(OCCWM_PARITY_SUITE, SmallVariantsForecastTokens) {
  const StFile& ref = reference("small");
  const auto c30 = inputs().at("probe_cells_30").ints();
  for (const char* variant : {"ccsa-only", "hsta-only", "occworld"}) {
    WorldRun r;
    run_world("small", variant, KernelIsa::kAuto, 2, r);
    if (::testing::Test::HasFatalFailure() || ::testing::Test::IsSkipped()) return;
    const std::string pre = std::string("variant.") + variant;
    const int cells = 900;
    std::vector<std::int32_t> pred;
    for (int t = 0; t < kFrames; ++t) {
      const auto a = argmax_cells(r.rec.get("logits", t));
      pred.insert(pred.end(), a.begin(), a.end());
    }
    const Agreement a = compare_ints(pred, ref.at(pre + ".pred_tokens").ints(),
                                     ref.at(pre + ".logit_margin").values(), 1e-4);
    const Agreement ar = compare_ints(
        std::vector<std::int32_t>(r.tokens.begin() + cells, r.tokens.end()),
        ref.at(pre + ".ar.pred_tokens").ints(), ref.at(pre + ".ar.logit_margin").values(), 1e-4);
    EXPECT_EQ(a.mismatch_away_from_ties, 0) << variant;
    EXPECT_EQ(ar.mismatch_away_from_ties, 0) << variant;
    const double e = relative_error(probe(r.rec.get("logits", kFrames - 1), c30),
                                    ref.at(pre + ".logits.probe").values());
    EXPECT_LE(e, kRtol) << variant;
    std::printf("[parity] small %-9s pred_tokens %.4f%%, ar %.4f%%, logits.probe rel err %.3g\n",
                variant, 100.0 * a.rate(), 100.0 * ar.rate(), e);
  }
}

}  // namespace
}  // namespace occwm::testing
