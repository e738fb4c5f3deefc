#pragma once
// Evaluation results as JSON (one object) and as markdown tables shaped like the paper's Table 1
// (next-state: per-class IoU, IoU, mIoU) and Table 2 (autoregressive: steps 1..6 and average).
// All scores are percentages (0..100); absent classes are null in JSON and "-" in markdown.
//
// For the autoregressive task `iou`, `miou` and `per_class_iou` are averages over the steps (of
// the per-step values; for a class, over the steps where it is present), `steps` lists each
// step, and `pooled` holds the scores of all steps' counts pooled.
#include <string>

#include <nlohmann/json.hpp>

#include "occwm/eval/protocol.h"
#include "occwm/metrics.h"

namespace occwm::eval {

// Percent value, or null when NaN.
nlohmann::json percent_or_null(double fraction);
// {class name: percent or null} for the semantic classes 1..s.classes-1.
nlohmann::json per_class_json(const Scores& s);

nlohmann::json to_json(const EvalResult& r);
std::string to_markdown(const EvalResult& r);

// The average over steps the report uses (mean of the per-step scores).
struct StepAverage {
  int classes = kNumClasses;
  double iou = 0.0;
  double miou = 0.0;
  std::array<double, kMaxClasses - 1> per_class{};  // NaN where absent in every step
};
StepAverage average_over_steps(const std::vector<Confusion>& steps);

}  // namespace occwm::eval
