#include "occwm/eval/model_forecaster.h"

#include <stdexcept>

#include "occwm/model_graph.h"

namespace occwm::eval {

namespace {
SessionParams params_for(int threads, std::optional<bool> world_model) {
  SessionParams p;
  p.threads = threads;
  p.world_model = world_model;
  return p;
}

void check(const Status& s, const char* what) {
  if (!s) throw std::runtime_error(std::string(what) + ": " + s.message());
}
}  // namespace

FramePose frame_pose(const Pose& p) {
  FramePose out;
  for (size_t i = 0; i < 16; ++i) {
    out.cam_to_world[i] = static_cast<double>(p.cam_to_world[i]);
    out.grid_to_world[i] = static_cast<double>(p.grid_to_world[i]);
  }
  return out;
}

ModelForecaster::ModelForecaster(std::shared_ptr<const Model> model, std::string name, int threads,
                                 std::optional<bool> world_model)
    : model_(std::move(model)),
      name_(std::move(name)),
      session_(model_, params_for(threads, world_model)),
      forecast_tokens_(model_->graph().has_tokenizer ? static_cast<size_t>(model_->token_count())
                                                     : 0) {
  if (!model_->has_world_model())
    throw std::invalid_argument(name_ + ": the model has no world model to forecast with");
}

namespace {
std::string table_text(const std::vector<ClassInfo>& classes) {
  std::string out = std::to_string(classes.size()) + " classes:";
  for (const auto& c : classes) out += " " + c.name;
  return out;
}
}  // namespace

int forecast_classes(const Model& model, const std::vector<ClassInfo>& classes,
                     const std::string& name) {
  const auto& mine = model.info().classes;
  // The same table, or (an aligned model) the data's table followed by classes of the model's.
  const bool extends = !model.graph().has_tokenizer && mine.size() > classes.size();
  bool same = mine.size() == classes.size() || extends;
  for (std::size_t i = 0; same && i < classes.size(); ++i) {
    same = mine[i].id == classes[i].id && mine[i].name == classes[i].name;
  }
  if (!same) {
    throw std::invalid_argument(name + ": the data's class table (" + table_text(classes) +
                                ") is not the model's (" + table_text(mine) +
                                "); use a model trained on this table");
  }
  return extends ? static_cast<int>(classes.size()) : 0;
}

void argmax_data_classes(std::span<const float> probs, int model_classes, int data_classes,
                         std::span<std::uint8_t> out) {
  const std::size_t k = static_cast<std::size_t>(model_classes);
  for (std::size_t v = 0; v < out.size(); ++v) {
    const float* p = probs.data() + v * k;
    int best = 0;
    for (int c = 1; c < data_classes; ++c)
      if (p[c] > p[best]) best = c;
    out[v] = static_cast<std::uint8_t>(best);
  }
}

void ModelForecaster::use_classes(const std::vector<ClassInfo>& classes) {
  data_classes_ = forecast_classes(*model_, classes, name_);
  probs_.clear();
  if (data_classes_ > 0)
    probs_.resize(static_cast<std::size_t>(model_->voxel_count()) *
                  static_cast<std::size_t>(model_->num_classes()));
}

void ModelForecaster::reset(const GridSpec& grid) {
  const auto& g = model_->info().grid;
  if (grid.dims[0] != g[0] || grid.dims[1] != g[1] || grid.dims[2] != g[2]) {
    throw std::invalid_argument(
        name_ + ": the sequence's grid " + std::to_string(grid.dims[0]) + "x" +
        std::to_string(grid.dims[1]) + "x" + std::to_string(grid.dims[2]) + " is not the model's " +
        std::to_string(g[0]) + "x" + std::to_string(g[1]) + "x" + std::to_string(g[2]));
  }
  session_.reset();
  have_forecast_ = false;
}

void ModelForecaster::observe(const Observation& obs) {
  const FramePose pose = frame_pose(obs.pose);
  if (obs.predicted) {
    if (!have_forecast_)
      throw std::logic_error(name_ + ": a predicted observation without an earlier forecast");
    // The world model gets its own argmax tokens back (none without it); a geometry head warps
    // the labels.
    const std::span<const std::int32_t> tokens =
        session_.runs_world_model() ? std::span<const std::int32_t>(forecast_tokens_)
                                    : std::span<const std::int32_t>();
    check(session_.observe_forecast(tokens, obs.labels, pose), "observe (forecast tokens)");
  } else {
    check(session_.observe(obs.labels, pose), "observe");
  }
  have_forecast_ = false;
}

void ModelForecaster::forecast(const Pose& next, std::span<std::uint8_t> out) {
  ForecastBuffers buf;
  if (data_classes_ > 0) {
    buf.class_probs = probs_;
  } else {
    buf.labels = out;
  }
  if (session_.runs_world_model()) buf.tokens = forecast_tokens_;
  check(session_.predict(frame_pose(next), buf), "predict");
  if (data_classes_ > 0) argmax_data_classes(probs_, model_->num_classes(), data_classes_, out);
  have_forecast_ = true;
}

ForecasterFactory model_factory(std::shared_ptr<const Model> model, const std::string& name,
                                int threads_per_session, std::optional<bool> world_model) {
  return [model = std::move(model), name, threads_per_session, world_model] {
    return std::make_unique<ModelForecaster>(model, name, threads_per_session, world_model);
  };
}

}  // namespace occwm::eval
