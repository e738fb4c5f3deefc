// Session snapshots (snapshot.h): a restored session forecasts bit for bit what the
// uninterrupted one does, for every kind of model and world-model setting; every refused
// snapshot names its problem and leaves the session as it was.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "format/zstd_codec.h"
#include "occsnap_generated.h"
#include "occwm/error.h"
#include "occwm/model_file.h"
#include "occwm/snapshot.h"
#include "test_aligned_model.h"
#include "test_geo_model.h"
#include "test_session_util.h"

namespace occwm::testing {
namespace {

using Bytes = std::vector<std::uint8_t>;

struct Out {
  std::vector<std::uint8_t> labels;
  std::vector<float> probs;
  std::vector<std::int32_t> tokens;
  Out(const Session& s, int k)
      : labels(static_cast<std::size_t>(k) * s.model().voxel_count()),
        probs(static_cast<std::size_t>(k) * s.model().voxel_count() * s.model().num_classes()),
        tokens(s.runs_world_model() && s.model().graph().has_tokenizer
                   ? static_cast<std::size_t>(k) * s.model().token_count()
                   : 0) {}
  ForecastBuffers buffers() { return {labels, probs, tokens, {}}; }
  bool operator==(const Out& o) const {
    return labels == o.labels && probs == o.probs && tokens == o.tokens;
  }
};

// What a session forecasts next: predict at frame t's pose and a 3-frame rollout from it.
std::pair<Out, Out> forecast(Session& s, int t) {
  Out one(s, 1), three(s, 3);
  EXPECT_TRUE(s.predict(stream_pose(t), one.buffers()));
  const std::vector<FramePose> future = {stream_pose(t), stream_pose(t + 1), stream_pose(t + 2)};
  EXPECT_TRUE(s.rollout(future, three.buffers()));
  return {one, three};
}

void observe(Session& s, int from, int to) {
  for (int t = from; t < to; ++t) ASSERT_TRUE(s.observe(stream_labels(t), stream_pose(t)));
}

// Session a observes frames 0..k-1 (and forecasts speculatively when `speculate`), is saved and
// restored into a fresh session b; both then observe k..n-1 and must forecast alike and hold the
// same committed state at every frame.
void expect_resumes(const std::shared_ptr<const Model>& m, const SessionParams& p, int k, int n,
                    bool speculate) {
  Session a(m, p);
  observe(a, 0, k);
  if (speculate && k > 0) forecast(a, k);
  const Bytes bytes = a.save_snapshot();
  Session b(m, p);
  b.restore_snapshot(bytes);
  EXPECT_EQ(b.frames_observed(), a.frames_observed());
  EXPECT_EQ(b.world_steps(), a.world_steps());
  EXPECT_TRUE(std::ranges::equal(b.last_tokens(), a.last_tokens()));
  // Saving the restored session gives the same file.
  EXPECT_EQ(b.save_snapshot(), bytes);
  // Right after the restore (b has no speculative step to reuse), then the committed states
  // frame by frame, then the forecasts again at the end.
  if (k > 0) {
    EXPECT_TRUE(forecast(a, k) == forecast(b, k)) << "frame " << k;
  }
  for (int t = k; t < n; ++t) {
    observe(a, t, t + 1);
    observe(b, t, t + 1);
    EXPECT_TRUE(a.save_snapshot() == b.save_snapshot()) << "after frame " << t;
  }
  EXPECT_TRUE(forecast(a, n) == forecast(b, n));
}

SessionParams world(std::optional<bool> on) {
  SessionParams p;
  p.world_model = on;
  return p;
}

TEST(Snapshot, PaperModelResumesBitForBit) {
  const auto m = small_model();
  expect_resumes(m, {}, 5, 8, false);
  expect_resumes(m, {}, 5, 7, true);
  expect_resumes(m, {}, 0, 2, false);  // an empty session
}

TEST(Snapshot, GeometryHeadResumesBitForBitWithAndWithoutTheWorldModel) {
  const auto m = geo_model(history_head(4));
  expect_resumes(m, world(std::nullopt), 6, 9, true);   // history ring wrapped
  expect_resumes(m, world(std::nullopt), 2, 5, false);  // not yet full
  expect_resumes(m, world(true), 6, 8, true);
}

TEST(Snapshot, AlignedModelResumesBitForBitAndItsAblationToo) {
  AlignedWeights w;
  w.history = 4;
  const auto m = aligned_model(w);
  expect_resumes(m, {}, 6, 9, true);
  expect_resumes(m, {}, 3, 5, false);
  expect_resumes(m, world(false), 6, 8, false);
  SessionParams two;
  two.threads = 2;  // another thread count restores the same state
  Session a(m, {});
  observe(a, 0, 6);
  Session b(m, two);
  b.restore_snapshot(a.save_snapshot());
  EXPECT_TRUE(forecast(a, 6) == forecast(b, 6));
}

TEST(Snapshot, FileRoundTripAndInfo) {
  const auto m = small_model();
  Session a(m, {});
  observe(a, 0, 4);
  const auto dir =
      std::filesystem::temp_directory_path() /
      ("occwm-snapshot-" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()));
  std::filesystem::create_directories(dir);
  const auto path = dir / "s.occsnap";
  a.save_snapshot(path);
  Session b(m, {});
  b.restore_snapshot(path);
  EXPECT_TRUE(forecast(a, 4) == forecast(b, 4));
  const Bytes bytes = a.save_snapshot();
  const SnapshotInfo info = read_snapshot_info(bytes);
  EXPECT_EQ(info.format_major, kSnapshotFormatMajor);
  EXPECT_EQ(info.model_name, m->info().name);
  EXPECT_EQ(info.frames_observed, 4);
  EXPECT_EQ(info.world_steps, 3);
  EXPECT_TRUE(info.world_model);
  EXPECT_EQ(info.file_bytes, bytes.size());
  EXPECT_LT(info.file_bytes, info.state_bytes) << "the state is compressed";
  EXPECT_THROW(b.restore_snapshot(dir / "missing.occsnap"), IoError);
  std::filesystem::remove_all(dir);
}

// Rebuilds a snapshot with some fields changed and a valid checksum (a file that passes the
// integrity checks but not the semantic ones).
struct Fields {
  std::uint16_t major;
  std::string model_name;
  bool world_model;
  int frames, hist_count, hist_newest;
  long steps;
  std::uint32_t layout;
  std::uint64_t state_size;
  Bytes state;
  std::vector<std::int32_t> tokens;
};

Bytes rewrite(const Bytes& file, const std::function<void(Fields&)>& change) {
  const auto* r = snap::GetSnapshot(file.data());
  Fields f{r->version_major(),
           r->model_name()->str(),
           r->world_model(),
           r->frames_observed(),
           r->history_count(),
           r->history_newest(),
           static_cast<long>(r->world_steps()),
           r->state_layout(),
           r->state_size(),
           Bytes(r->state_zstd()->begin(), r->state_zstd()->end()),
           r->pending_tokens()
               ? std::vector<std::int32_t>(r->pending_tokens()->begin(), r->pending_tokens()->end())
               : std::vector<std::int32_t>{}};
  change(f);
  flatbuffers::FlatBufferBuilder fb;
  const auto writer = fb.CreateString(r->writer()->str());
  const auto name = fb.CreateString(f.model_name);
  const auto prec = fb.CreateString(r->precision()->str());
  const auto isa = fb.CreateString(r->isa()->str());
  const auto state = fb.CreateVector(f.state);
  const auto tokens = fb.CreateVector(f.tokens);
  snap::SnapshotBuilder b(fb);
  b.add_version_major(f.major);
  b.add_version_minor(r->version_minor());
  b.add_writer(writer);
  b.add_model_name(name);
  b.add_model_checksum(r->model_checksum());
  b.add_voxel_count(r->voxel_count());
  b.add_token_count(r->token_count());
  b.add_world_model(f.world_model);
  b.add_precision(prec);
  b.add_isa(isa);
  b.add_frames_observed(f.frames);
  b.add_world_steps(f.steps);
  b.add_pending_pose(r->pending_pose());
  b.add_history_count(f.hist_count);
  b.add_history_newest(f.hist_newest);
  b.add_state_layout(f.layout);
  b.add_state_size(f.state_size);
  b.add_state_zstd(state);
  b.add_pending_tokens(tokens);
  snap::FinishSnapshotBuffer(fb, b.Finish());
  Bytes out(fb.GetBufferPointer(), fb.GetBufferPointer() + fb.GetSize());
  const std::uint64_t sum = model_checksum(out);
  out.insert(out.end(), {'O', 'C', 'S', 'N', 'S', 'U', 'M', '1'});
  const auto* s = reinterpret_cast<const std::uint8_t*>(&sum);
  out.insert(out.end(), s, s + sizeof sum);
  return out;
}

// Expects `bytes` to be refused with a FormatError containing `what`, and `s` unchanged: its
// committed state (its own snapshot) is still its twin's, which was never offered the file.
void expect_refused(Session& s, Session& twin, const Bytes& bytes, const std::string& what) {
  try {
    s.restore_snapshot(bytes);
    ADD_FAILURE() << "accepted; expected a refusal naming: " << what;
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos)
        << "message: " << e.what() << "\nexpected to contain: " << what;
  }
  EXPECT_EQ(s.frames_observed(), twin.frames_observed());
  EXPECT_EQ(s.world_steps(), twin.world_steps());
  EXPECT_TRUE(s.save_snapshot() == twin.save_snapshot()) << what;
}

TEST(Snapshot, EveryRefusalNamesItsProblemAndChangesNothing) {
  AlignedWeights w;
  w.history = 4;
  const auto m = aligned_model(w);
  Session a(m, {});
  observe(a, 0, 6);
  const Bytes good = a.save_snapshot();
  Session s(m, {}), twin(m, {});
  observe(s, 0, 2);
  observe(twin, 0, 2);

  Bytes damaged = good;
  damaged[damaged.size() / 2] ^= 0x10;
  expect_refused(s, twin, damaged, "checksum mismatch");
  expect_refused(s, twin, Bytes(good.begin(), good.begin() + good.size() / 2),
                 "no checksum trailer");
  expect_refused(s, twin, Bytes(5, 0), "too short");
  expect_refused(s, twin, Bytes(100, 7), "not an occwm session snapshot");
  expect_refused(s, twin, rewrite(good, [](Fields& f) { f.major = 2; }), "newer than this reader");
  expect_refused(s, twin, rewrite(good, [](Fields& f) { f.model_name = "another"; }),
                 "taken with model 'another'");
  expect_refused(s, twin, rewrite(good, [](Fields& f) { f.world_model = false; }),
                 "world model off; this session runs it on");
  expect_refused(s, twin, rewrite(good, [](Fields& f) { f.layout = 99; }), "state layout 99");
  expect_refused(s, twin, rewrite(good, [](Fields& f) { f.state_size += 8; }),
                 "bytes; this session");
  expect_refused(s, twin, rewrite(good, [](Fields& f) { f.state.resize(f.state.size() / 2); }),
                 "state");
  expect_refused(s, twin, rewrite(good, [](Fields& f) { f.frames = -1; }), "negative counters");
  expect_refused(s, twin, rewrite(good, [](Fields& f) { f.steps = 2; }),
                 "2 committed world steps after 6 frames");
  expect_refused(s, twin, rewrite(good, [](Fields& f) { f.hist_newest = 4; }), "history ring");
  expect_refused(s, twin, rewrite(good, [](Fields& f) { f.tokens.assign(900, 0); }),
                 "pending tokens");

  // Another model of the same layout (its name differs), and one of another layout.
  auto g = std::make_shared<ModelGraph>(*aligned_graph(w));
  g->info.name = "renamed";
  Session other(Model::from_graph(g), {}), other_twin(Model::from_graph(g), {});
  observe(other, 0, 1);
  observe(other_twin, 0, 1);
  expect_refused(other, other_twin, good, "this session runs 'renamed'");
  Session paper(small_model(), {}), paper_twin(small_model(), {});
  observe(paper, 0, 1);
  observe(paper_twin, 0, 1);
  expect_refused(paper, paper_twin, good, "bytes; this session");
  // The ablation's snapshot does not restore a session that runs the world model.
  Session off(m, world(false));
  observe(off, 0, 3);
  expect_refused(s, twin, off.save_snapshot(), "world model off; this session runs it on");

  // After all that, s forecasts as its twin, and the good one restores.
  EXPECT_TRUE(forecast(s, 2) == forecast(twin, 2));
  s.restore_snapshot(good);
  EXPECT_TRUE(forecast(s, 6) == forecast(a, 6));
}

TEST(Snapshot, StateValuesAreCheckedNotTrusted) {
  // A state whose bytes decode (and whose checksum is right) but hold a NaN in a ring, or a
  // label no frame can have in the history.
  AlignedWeights w;
  w.history = 4;
  const auto m = aligned_model(w);
  Session a(m, {});
  observe(a, 0, 6);
  const Bytes good = a.save_snapshot();
  const auto* r = snap::GetSnapshot(good.data());
  const Bytes raw = detail::zstd_decompress({r->state_zstd()->data(), r->state_zstd()->size()},
                                            r->state_size(), "test");
  Session s(m, {}), twin(m, {});
  observe(s, 0, 1);
  observe(twin, 0, 1);
  auto with_state = [&](const std::function<void(Bytes&)>& change) {
    return rewrite(good, [&](Fields& f) {
      Bytes state = raw;
      change(state);
      f.state = detail::zstd_compress(state, 1);
    });
  };
  expect_refused(s, twin, with_state([](Bytes& b) {
                   const float nan = std::numeric_limits<float>::quiet_NaN();
                   std::memcpy(b.data(), &nan, sizeof nan);
                 }),
                 "non-finite value at byte 0");
  // The region ends with the history's labels (4 frames) and then their poses.
  const std::size_t last_label = raw.size() - 4 * sizeof(FramePose) - 1;
  expect_refused(s, twin, with_state([&](Bytes& b) { b[last_label] = 200; }),
                 "history frame 3, voxel 129599 is 200");
  expect_refused(s, twin, with_state([&](Bytes& b) {
                   const double bad = 2.0;  // a scaled rotation
                   std::memcpy(b.data() + raw.size() - sizeof(FramePose), &bad, sizeof bad);
                 }),
                 "history pose");
}

}  // namespace
}  // namespace occwm::testing
