// libFuzzer target: a Session driven through random call sequences (issue 13 part 2).
//
// The input is a program: each op byte picks observe / observe_tokens / predict / rollout /
// reset / encode / decode, and the bytes after it its arguments: labels (any byte, so 12..254
// included), tokens (any int32), poses (rigid, NaN, Inf, non-rigid, huge translations, raw
// doubles), buffer sizes and rollout lengths (right or wrong). Checked for every call:
// - it returns a Status (nothing throws or crashes; a failure carries a message);
// - a refused call changes nothing: a twin session that is given only the calls that
//   succeeded stays bit-identical (its next forecast, frames_observed, world_steps).
// The model: the file named by OCCWM_FUZZ_SESSION_MODEL (scripts/fuzz.sh passes tiny 4x4x2
// models, a geometry-head one and an aligned one without tokenizer, so that an execution costs
// microseconds).
#include <fuzzer/FuzzedDataProvider.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <vector>

#include "occwm/model.h"
#include "occwm/model_graph.h"
#include "occwm/session.h"

namespace {

using occwm::FramePose;
using occwm::Session;
using occwm::Status;

std::shared_ptr<const occwm::Model> g_model;

void die(const char* what) {
  std::fprintf(stderr, "fuzz_session: %s\n", what);
  std::abort();
}

FramePose rigid(double yaw, double tx, double ty) {
  FramePose p;
  const double c = std::cos(yaw), s = std::sin(yaw);
  p.grid_to_world = {c, -s, 0, tx, s, c, 0, ty, 0, 0, 1, 0, 0, 0, 0, 1};
  p.cam_to_world = {0, 0, 1, tx, -1, 0, 0, ty, 0, -1, 0, 1.2, 0, 0, 0, 1};
  return p;
}

FramePose make_pose(FuzzedDataProvider& in) {
  const int kind = in.ConsumeIntegralInRange<int>(0, 7);
  FramePose p = rigid(in.ConsumeIntegralInRange<int>(-8, 8) * 0.1,
                      in.ConsumeIntegralInRange<int>(-50, 50) * 0.04,
                      in.ConsumeIntegralInRange<int>(-50, 50) * 0.04);
  auto& m = in.ConsumeBool() ? p.cam_to_world : p.grid_to_world;
  const auto at = in.ConsumeIntegralInRange<std::size_t>(0, 15);
  switch (kind) {
    case 0:
    case 1:
    case 2:
      break;  // valid (most of the time)
    case 3:
      m[at] = std::numeric_limits<double>::quiet_NaN();
      break;
    case 4:
      m[at] = std::numeric_limits<double>::infinity();
      break;
    case 5:
      m[0] *= 3.0;  // not orthonormal
      break;
    case 6:
      m[3] = 1e30;  // a huge translation
      break;
    default:
      for (auto& v : m) v = in.ConsumeFloatingPoint<double>();
      break;
  }
  return p;
}

// A span size: mostly right, sometimes wrong.
std::size_t size_for(FuzzedDataProvider& in, std::size_t right) {
  switch (in.ConsumeIntegralInRange<int>(0, 5)) {
    case 0:
      return 0;
    case 1:
      return right > 0 ? right - 1 : 1;
    case 2:
      return right + 1;
    default:
      return right;
  }
}

struct Buffers {
  std::vector<std::uint8_t> labels;
  std::vector<std::int32_t> tokens;
};

// Both sessions' next forecast at a fixed valid pose, labels and tokens.
bool same_next_forecast(Session& a, Session& b, int frame) {
  const auto v = static_cast<std::size_t>(g_model->voxel_count());
  const auto c = static_cast<std::size_t>(g_model->token_count());
  // Tokens only where the model has them (an aligned model refuses them).
  const bool tok = g_model->graph().has_tokenizer;
  Buffers x{std::vector<std::uint8_t>(v), std::vector<std::int32_t>(tok ? c : 0)};
  Buffers y = x;
  const FramePose p = rigid(0.05 * frame, 0.04 * frame, 0.0);
  const Status sa = a.predict(p, {x.labels, {}, x.tokens, {}});
  const Status sb = b.predict(p, {y.labels, {}, y.tokens, {}});
  if (sa.is_ok() != sb.is_ok() || sa.code() != sb.code()) return false;
  return x.labels == y.labels && x.tokens == y.tokens;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  const char* path = std::getenv("OCCWM_FUZZ_SESSION_MODEL");
  if (path == nullptr)
    die("set OCCWM_FUZZ_SESSION_MODEL to a small .occwm model (scripts/fuzz.sh)");
  g_model = occwm::Model::load(path);
  if (!g_model->has_world_model()) die("the session fuzzer needs a model with a world model");
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzedDataProvider in(data, size);
  constexpr int kMaxRollout = 4;
  // The world model runs even where the model's default session would skip it (a warp-only
  // geometry head): the token calls and the world step are what this fuzzer is for.
  occwm::SessionParams params;
  params.max_rollout = kMaxRollout;
  params.world_model = true;
  Session s(g_model, params);
  Session twin(g_model, params);
  const auto v = static_cast<std::size_t>(g_model->voxel_count());
  const auto c = static_cast<std::size_t>(g_model->token_count());
  const int codes = g_model->codebook_size();
  std::vector<std::uint8_t> labels(v + 1);
  std::vector<std::int32_t> tokens(c + 1);
  std::vector<std::uint8_t> out_labels((kMaxRollout + 2) * v + 1);
  std::vector<std::int32_t> out_tokens((kMaxRollout + 2) * c + 1);
  for (int op_index = 0; op_index < 24 && in.remaining_bytes() > 0; ++op_index) {
    const int op = in.ConsumeIntegralInRange<int>(0, 6);
    Status st;
    bool changes_state = false;  // a successful call the twin must also see
    FramePose pose;
    std::size_t n = 0;
    switch (op) {
      case 0: {  // observe
        n = size_for(in, v);
        const bool hostile = in.ConsumeIntegralInRange<int>(0, 3) == 0;
        for (std::size_t i = 0; i < n; ++i) {
          const auto b = in.ConsumeIntegral<std::uint8_t>();
          labels[i] = hostile ? b : static_cast<std::uint8_t>(b % 13 == 12 ? 255 : b % 13);
        }
        pose = make_pose(in);
        st = s.observe({labels.data(), n}, pose);
        changes_state = true;
        break;
      }
      case 1: {  // observe_tokens
        n = size_for(in, c);
        const bool hostile = in.ConsumeIntegralInRange<int>(0, 3) == 0;
        for (std::size_t i = 0; i < n; ++i) {
          const auto t = in.ConsumeIntegral<std::int32_t>();
          tokens[i] = hostile || codes == 0
                          ? t
                          : static_cast<std::int32_t>(static_cast<std::uint32_t>(t) %
                                                      static_cast<std::uint32_t>(codes));
        }
        pose = make_pose(in);
        st = s.observe_tokens({tokens.data(), n}, pose);
        changes_state = true;
        break;
      }
      case 2: {  // predict
        pose = make_pose(in);
        st = s.predict(
            pose,
            {{out_labels.data(), size_for(in, v)}, {}, {out_tokens.data(), size_for(in, c)}, {}});
        break;
      }
      case 3: {  // rollout
        const int k = in.ConsumeIntegralInRange<int>(0, kMaxRollout + 2);
        std::vector<FramePose> future;
        for (int i = 0; i < k; ++i) future.push_back(make_pose(in));
        const auto kk = static_cast<std::size_t>(k);
        st = s.rollout(future, {{out_labels.data(), size_for(in, kk * v)},
                                {},
                                {out_tokens.data(), size_for(in, kk * c)},
                                {}});
        break;
      }
      case 4:  // reset
        s.reset();
        twin.reset();
        continue;
      case 5: {  // encode
        n = size_for(in, v);
        for (std::size_t i = 0; i < n; ++i) labels[i] = in.ConsumeIntegral<std::uint8_t>();
        st = s.encode({labels.data(), n}, {out_tokens.data(), size_for(in, c)});
        break;
      }
      default: {  // decode
        n = size_for(in, c);
        for (std::size_t i = 0; i < n; ++i)
          tokens[i] = in.ConsumeIntegral<std::int32_t>() % (codes + 2);
        st = s.decode({tokens.data(), n}, {out_labels.data(), size_for(in, v)});
        break;
      }
    }
    if (!st.is_ok() && st.message()[0] == '\0') die("a failed call without a message");
    if (st.is_ok() && changes_state) {
      const Status t = op == 0 ? twin.observe({labels.data(), n}, pose)
                               : twin.observe_tokens({tokens.data(), n}, pose);
      if (!t.is_ok()) die("the twin refused a call the session accepted");
    }
    if (!st.is_ok()) {  // a refused call: the session must be exactly as its twin
      if (s.frames_observed() != twin.frames_observed() || s.world_steps() != twin.world_steps()) {
        die("a refused call changed frames_observed / world_steps");
      }
      if (!same_next_forecast(s, twin, op_index)) die("a refused call changed the next forecast");
    }
  }
  return 0;
}
