#include "engine.h"

#include <filesystem>
#include <stdexcept>

#include "occwm/model.h"
#include "occwm/model_graph.h"
#include "occwm/session.h"
#include "occwm/snapshot.h"

namespace occwm::ros_node {
namespace {

FramePose to_frame_pose(const Pose& p) {
  FramePose f;
  f.cam_to_world = p.cam_to_world;
  f.grid_to_world = p.grid_to_world;
  return f;
}

Precision parse_precision(const std::string& s) {
  if (s == "auto") return Precision::kAuto;
  if (s == "fp32") return Precision::kFp32;
  if (s == "bf16") return Precision::kBf16;
  throw std::invalid_argument("precision must be auto, fp32 or bf16, got '" + s + "'");
}

}  // namespace

struct Engine::Impl {
  std::shared_ptr<const Model> model;
  std::unique_ptr<Session> session;
  std::vector<FramePose> poses;  // forecast scratch
};

Engine::Engine(const std::string& model_path, int threads, const std::string& precision)
    : impl_(std::make_unique<Impl>()) {
  impl_->model = Model::load(model_path);
  SessionParams p;
  p.threads = threads;
  p.precision = parse_precision(precision);
  impl_->session = std::make_unique<Session>(impl_->model, p);
  const Model& m = *impl_->model;
  facts_.name = m.info().name;
  facts_.grid = m.info().grid;
  facts_.voxel_size = m.info().voxel_size;
  facts_.voxel_count = m.voxel_count();
  facts_.num_classes = m.num_classes();
  facts_.colours.assign(static_cast<std::size_t>(facts_.num_classes), {128, 128, 128});
  for (const ClassInfo& c : m.info().classes)
    if (c.id < facts_.colours.size()) facts_.colours[c.id] = c.rgb;
}

Engine::~Engine() = default;

EngineCounts Engine::counts() const {
  const Session& s = *impl_->session;
  EngineCounts c;
  c.frames_observed = s.frames_observed();
  c.world_steps = s.world_steps();
  c.last_observe = observe_outcome_name(s.last_observe());
  c.reset_by_pose_jump = s.last_observe() == ObserveOutcome::kResetByPoseJump;
  c.pose_jump_resets = s.faults().pose_jump_resets;
  c.unknown_frames_skipped = s.faults().unknown_frames_skipped;
  return c;
}

std::string Engine::precision() const { return precision_name(impl_->session->precision()); }
bool Engine::runs_world_model() const { return impl_->session->runs_world_model(); }

std::string Engine::observe(const std::vector<std::uint8_t>& labels, const Pose& pose) {
  const Status s = impl_->session->observe(labels, to_frame_pose(pose));
  return s ? std::string() : std::string(s.message());
}

std::string Engine::forecast(const std::vector<Pose>& poses, std::vector<std::uint8_t>& out) {
  impl_->poses.clear();
  for (const Pose& p : poses) impl_->poses.push_back(to_frame_pose(p));
  out.resize(static_cast<std::size_t>(facts_.voxel_count) * poses.size());
  const ForecastBuffers b{out, {}, {}, {}};
  const Status s = impl_->poses.size() == 1 ? impl_->session->predict(impl_->poses[0], b)
                                            : impl_->session->rollout(impl_->poses, b);
  return s ? std::string() : std::string(s.message());
}

void Engine::save_snapshot(const std::string& path) const {
  impl_->session->save_snapshot(std::filesystem::path(path));
}

void Engine::restore_snapshot(const std::string& path) {
  impl_->session->restore_snapshot(std::filesystem::path(path));
}

}  // namespace occwm::ros_node
