#pragma once
// The learned forecaster: a runtime Session behind the evaluation loop's Forecaster interface.
//
// Teacher-forced observations go through Session::observe (tokenised by the model's tokenizer).
// An observation flagged `predicted` (the autoregressive protocol feeding a forecast back) is
// appended as the forecast's own argmax tokens through Session::observe_tokens, as the reference
// does (docs/export-format.md "Autoregressive use"): the decoded labels are not re-tokenised.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "occwm/eval/forecaster.h"
#include "occwm/model.h"
#include "occwm/session.h"

namespace occwm::eval {

class ModelForecaster final : public Forecaster {
 public:
  // `threads`: the session's kernel threads (the evaluation loop runs scenes in parallel too);
  // `world_model`: SessionParams::world_model (unset: what the model needs; false: the model's
  // ablation, where it has one).
  ModelForecaster(std::shared_ptr<const Model> model, std::string name, int threads = 1,
                  std::optional<bool> world_model = std::nullopt);

  [[nodiscard]] std::string name() const override { return name_; }
  // Refuses data whose class table is not the model's (count and names), naming both. A model
  // whose table extends the data's (the aligned model's person class) forecasts the data's
  // classes: the argmax of its class probabilities over them.
  void use_classes(const std::vector<ClassInfo>& classes) override;
  void reset(const GridSpec& grid) override;
  void observe(const Observation& obs) override;
  void forecast(const Pose& next, std::span<std::uint8_t> out) override;

 private:
  std::shared_ptr<const Model> model_;
  std::string name_;
  Session session_;
  std::vector<std::int32_t> forecast_tokens_;  // the latest forecast's argmax codes (none
                                               // without a tokenizer)
  bool have_forecast_ = false;
  int data_classes_ = 0;      // < the model's: forecasts restricted to the data's classes
  std::vector<float> probs_;  // their class probabilities then
};

// Labels over the first `data_classes` classes only: per voxel the argmax of its class
// probabilities (probs: [voxel][model_classes]) among them, lowest index on ties. For a model
// whose class table extends the data's (the aligned model's person class on 12-class data).
void argmax_data_classes(std::span<const float> probs, int model_classes, int data_classes,
                         std::span<std::uint8_t> out);

// The number of the data's classes a model forecasts: the data's count when the model's table
// extends it (a model without tokenizer, its first classes the data's, by id and name), 0 when
// the tables are the same; throws std::invalid_argument otherwise, naming both.
int forecast_classes(const Model& model, const std::vector<ClassInfo>& data_classes,
                     const std::string& name);

// FramePose of an evaluation pose (float .occseq matrices, widened exactly to double).
FramePose frame_pose(const Pose& p);

// A factory for evaluate_files(): one session per scene on the shared model.
ForecasterFactory model_factory(std::shared_ptr<const Model> model, const std::string& name,
                                int threads_per_session = 1,
                                std::optional<bool> world_model = std::nullopt);

}  // namespace occwm::eval
