#include "runtime_bench.h"

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <vector>

#include "occwm/model_graph.h"
#include "occwm/session.h"

namespace occwm::bench {

namespace {

// Every engine is fed the frame's observation channel (sequence format 1.2; the ground truth
// where the frame has none): its labels and the poses the robot believed.
FramePose pose_of(const Frame& f) {
  FramePose p;
  const Mat4& c2w = observed_cam_to_world(f);
  const Mat4& g2w = observed_grid_to_world(f);
  for (std::size_t i = 0; i < 16; ++i) {
    p.cam_to_world[i] = static_cast<double>(c2w[i]);
    p.grid_to_world[i] = static_cast<double>(g2w[i]);
  }
  return p;
}

void check(const Status& s, const char* what) {
  if (!s) throw std::runtime_error(std::string("bench: ") + what + ": " + s.message());
}

// Walks the sequence as one endless stream: when the frames run out the session is reset and
// refilled with a full window (untimed), so every timed call sees a full history.
class Stream {
 public:
  Stream(Session& session, const Sequence& seq, int window)
      : session_(session), seq_(seq), window_(window) {
    if (static_cast<int>(seq.frames.size()) < window + 8) {
      throw std::runtime_error("bench: the sequence has " + std::to_string(seq.frames.size()) +
                               " frames; it needs at least " + std::to_string(window + 8));
    }
    refill();
  }
  // The next frame to be observed; refills first when fewer than `ahead` frames remain after it.
  std::size_t next(int ahead) {
    if (next_ + static_cast<std::size_t>(ahead) >= seq_.frames.size()) refill();
    return next_;
  }
  void observe_next() {
    const Frame& f = seq_.frames[next_];
    check(session_.observe(observed_labels(f), pose_of(f)), "observe");
    ++next_;
  }
  const Frame& frame(std::size_t i) const { return seq_.frames[i]; }

 private:
  void refill() {
    session_.reset();
    next_ = 0;
    for (int i = 0; i < window_; ++i) observe_next();
  }
  Session& session_;
  const Sequence& seq_;
  int window_;
  std::size_t next_ = 0;
};

}  // namespace

RuntimeBenchResult run_runtime_bench(const std::shared_ptr<const Model>& model, const Sequence& seq,
                                     const RuntimeBenchOptions& opts) {
  if (!model->has_world_model()) throw std::runtime_error("bench: a tokenizer-only model");
  SessionParams params;
  params.threads = opts.threads;
  params.max_rollout = 6;
  params.precision = opts.precision;
  params.world_model = opts.world_model;
  Session session(model, params);
  RuntimeBenchResult r;
  r.world_model = session.runs_world_model();
  r.threads = opts.threads;
  r.isa = kernel_isa_name(session.isa());
  r.precision = precision_name(session.precision());
  r.arena_bytes = session.arena_size();
  const std::size_t voxels = static_cast<std::size_t>(model->voxel_count());
  std::vector<std::uint8_t> labels(voxels * 6);
  ForecastBuffers one;
  one.labels = std::span<std::uint8_t>(labels.data(), voxels);
  ForecastBuffers six;
  six.labels = labels;
  Stream stream(session, seq, model->history_window());

  // Each iteration: predict at the pose of the next frame, then observe that frame (which reuses
  // the speculative step), as a fixed-rate robot loop does.
  std::vector<double> predict_ms, observe_ms, step_ms;
  const int total = opts.warmup + opts.reps;
  for (int i = 0; i < total; ++i) {
    const std::size_t n = stream.next(1);
    const auto t0 = std::chrono::steady_clock::now();
    check(session.predict(pose_of(stream.frame(n)), one), "predict");
    const auto t1 = std::chrono::steady_clock::now();
    stream.observe_next();
    const auto t2 = std::chrono::steady_clock::now();
    if (i < opts.warmup) continue;
    predict_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    observe_ms.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
    step_ms.push_back(std::chrono::duration<double, std::milli>(t2 - t0).count());
  }
  // The tokenizer alone (Session::encode of the next frames): what every other engine's observe
  // runs, and what the runtime's observe runs besides committing the world step (nothing of it
  // in a session without the world model).
  // An aligned model has no tokenizer: no encode stage.
  std::vector<std::int32_t> tokens(static_cast<std::size_t>(model->token_count()));
  std::vector<double> encode_ms;
  for (int i = 0; i < total && model->graph().has_tokenizer; ++i) {
    const Frame& f = seq.frames[static_cast<std::size_t>(i) % seq.frames.size()];
    const auto t0 = std::chrono::steady_clock::now();
    check(session.encode(observed_labels(f), tokens), "encode");
    const double t = elapsed_ms(t0);
    if (i >= opts.warmup) encode_ms.push_back(t);
  }
  if (!encode_ms.empty()) r.ops["encode"] = summarize(encode_ms);
  r.ops["predict"] = summarize(predict_ms);
  r.ops["observe"] = summarize(observe_ms);
  r.ops["step"] = summarize(step_ms);

  auto rollout = [&](std::size_t k, const ForecastBuffers& out) {
    const std::size_t n = stream.next(static_cast<int>(k));
    std::vector<FramePose> poses;  // small, built outside the timed call
    for (std::size_t j = 0; j < k; ++j) poses.push_back(pose_of(stream.frame(n + j)));
    const auto t0 = std::chrono::steady_clock::now();
    check(session.rollout(poses, out), "rollout");
    const double ms = elapsed_ms(t0);
    stream.observe_next();  // move on so consecutive rollouts start from different frames
    return ms;
  };
  for (auto [name, k] : {std::pair<const char*, std::size_t>{"rollout_step", 1}, {"rollout6", 6}}) {
    std::vector<double> ms;
    const int reps = k == 6 ? std::max(3, opts.reps / 3) : opts.reps;
    const int warm = k == 6 ? std::max(1, opts.warmup / 2) : opts.warmup;
    for (int i = 0; i < warm + reps; ++i) {
      const double t = rollout(k, k == 6 ? six : one);
      if (i >= warm) ms.push_back(t);
    }
    r.ops[name] = summarize(ms);
  }
  return r;
}

RuntimeForecast runtime_check_forecast(const std::shared_ptr<const Model>& model,
                                       const Sequence& seq, Precision precision) {
  SessionParams params;
  params.precision = precision;
  Session session(model, params);
  const int window = model->history_window();
  if (static_cast<int>(seq.frames.size()) <= window)
    throw std::runtime_error("bench: the sequence is shorter than the history window");
  for (int i = 0; i < window; ++i) {
    const Frame& f = seq.frames[static_cast<std::size_t>(i)];
    check(session.observe(observed_labels(f), pose_of(f)), "observe");
  }
  RuntimeForecast r;
  r.labels.resize(static_cast<std::size_t>(model->voxel_count()));
  // Tokens where the session forecasts them (not a warp-only head's default session).
  if (model->graph().has_tokenizer && session.runs_world_model())
    r.tokens.resize(static_cast<std::size_t>(model->token_count()));
  ForecastBuffers out;
  out.labels = r.labels;
  out.tokens = r.tokens;
  check(session.predict(pose_of(seq.frames[static_cast<std::size_t>(window)]), out), "predict");
  return r;
}

TimingStats time_model_load(const std::filesystem::path& path, int reps) {
  return time_op([&] { (void)Model::load(path); }, 1, reps);
}

nlohmann::json to_json(const RuntimeBenchResult& r) {
  nlohmann::json j;
  j["threads"] = r.threads;
  j["isa"] = r.isa;
  j["precision"] = r.precision;
  j["world_model"] = r.world_model;
  j["arena_bytes"] = r.arena_bytes;
  for (const auto& [name, s] : r.ops) {
    j[name + "_ms"] = to_json(s);
    j[name + "_ms_p50"] = s.p50;
  }
  return j;
}

}  // namespace occwm::bench
