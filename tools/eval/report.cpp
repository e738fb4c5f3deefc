#include "occwm/eval/report.h"

#include <fmt/format.h>

#include <cmath>
#include <limits>

#include "occwm/classes.h"

namespace occwm::eval {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string cell(double fraction) {
  return std::isnan(fraction) ? std::string("-") : fmt::format("{:.2f}", fraction * 100.0);
}

std::string_view class_name(int c) { return class_entry(c).name; }

// The per-class cells of classes 1..classes-1.
template <class PerClass>
std::string class_cells(const PerClass& v, int classes) {
  std::string out;
  for (int c = 1; c < classes; ++c)
    out += fmt::format(" {} |", cell(v[static_cast<std::size_t>(c - 1)]));
  return out;
}

nlohmann::json absent_list(const Scores& s) {
  auto out = nlohmann::json::array();
  for (int c = 1; c < s.classes; ++c) {
    if (!s.present[static_cast<std::size_t>(c - 1)]) out.push_back(class_name(c));
  }
  return out;
}

}  // namespace

nlohmann::json percent_or_null(double fraction) {
  if (std::isnan(fraction)) return nullptr;
  return fraction * 100.0;
}

nlohmann::json per_class_json(const Scores& s) {
  auto out = nlohmann::json::object();
  for (int c = 1; c < s.classes; ++c) {
    out[std::string(class_name(c))] = percent_or_null(s.per_class[static_cast<std::size_t>(c - 1)]);
  }
  return out;
}

StepAverage average_over_steps(const std::vector<Confusion>& steps) {
  StepAverage a;
  if (steps.empty()) {
    a.iou = a.miou = kNaN;
    a.per_class.fill(kNaN);
    return a;
  }
  a.classes = steps.front().classes;
  for (const auto& c : steps) {
    if (c.total() > 0) a.classes = c.classes;
  }
  const auto semantic = static_cast<std::size_t>(a.classes - 1);
  std::array<int, kMaxClasses - 1> n{};
  double iou = 0.0, miou = 0.0;
  for (const auto& c : steps) {
    const Scores s = score(c);
    iou += s.iou;
    miou += s.miou;
    for (std::size_t k = 0; k < semantic; ++k) {
      if (s.present[k]) {
        a.per_class[k] += s.per_class[k];
        ++n[k];
      }
    }
  }
  const auto ns = static_cast<double>(steps.size());
  a.iou = iou / ns;  // NaN if any step is NaN: reported as null, never hidden
  a.miou = miou / ns;
  for (std::size_t k = 0; k < a.per_class.size(); ++k) {
    a.per_class[k] = k >= semantic || n[k] == 0 ? kNaN : a.per_class[k] / n[k];
  }
  return a;
}

nlohmann::json to_json(const EvalResult& r) {
  nlohmann::json j;
  j["task"] = r.task;
  j["region"] = r.region;
  j["method"] = r.method;
  j["units"] = "percent";
  j["scenes"] = r.scenes;
  if (r.task != "files") {  // the reference's keys: windows (units evaluated) and their stride
    j["sliding"] = r.sliding;
    j["windows"] = r.windows;
    j["window_stride"] = r.sliding ? nlohmann::json(r.window_stride) : nlohmann::json(nullptr);
  }
  j["frames_evaluated"] = r.frames_evaluated;
  const Scores pooled = score(r.pooled);
  j["voxels"] = pooled.voxels;
  const bool ar = r.task == "autoregressive";
  if (ar) {
    const StepAverage avg = average_over_steps(r.steps);
    j["iou"] = percent_or_null(avg.iou);
    j["miou"] = percent_or_null(avg.miou);
    auto pc = nlohmann::json::object();
    for (int c = 1; c < avg.classes; ++c) {
      pc[std::string(class_name(c))] =
          percent_or_null(avg.per_class[static_cast<std::size_t>(c - 1)]);
    }
    j["per_class_iou"] = pc;
    j["average"] = "mean of the per-step scores over the steps";
    auto steps = nlohmann::json::array();
    for (std::size_t s = 0; s < r.steps.size(); ++s) {
      const Scores ss = score(r.steps[s]);
      steps.push_back({{"step", s + 1},
                       {"iou", percent_or_null(ss.iou)},
                       {"miou", percent_or_null(ss.miou)},
                       {"per_class_iou", per_class_json(ss)},
                       {"voxels", ss.voxels}});
    }
    j["steps"] = steps;
    j["pooled"] = {{"iou", percent_or_null(pooled.iou)},
                   {"miou", percent_or_null(pooled.miou)},
                   {"per_class_iou", per_class_json(pooled)}};
  } else {
    j["iou"] = percent_or_null(pooled.iou);
    j["miou"] = percent_or_null(pooled.miou);
    j["per_class_iou"] = per_class_json(pooled);
  }
  j["absent_classes"] = absent_list(pooled);
  return j;
}

std::string to_markdown(const EvalResult& r) {
  std::string out;
  const Scores pooled = score(r.pooled);
  const std::string what = r.sliding ? fmt::format("{} windows (stride {}) of {} scenes", r.windows,
                                                   r.window_stride, r.scenes)
                                     : fmt::format("{} scenes", r.scenes);
  out += fmt::format(
      "Task: {}, region: {}, method: {}; {}, {} frames scored, {} voxels "
      "in total. Scores in percent; \"-\" = class absent from ground truth and "
      "forecast (left out of mIoU).\n\n",
      r.task, r.region, r.method, what, r.frames_evaluated, pooled.voxels);
  const int classes = pooled.classes;
  auto class_header = [&] {
    std::string h = "|";
    std::string sep = "|";
    for (int c = 1; c < classes; ++c) {
      h += fmt::format(" {} |", class_name(c));
      sep += "---:|";
    }
    return std::make_pair(h, sep);
  };
  if (r.task == "autoregressive") {
    std::string h = "| Method |", sep = "|---|";
    for (std::size_t s = 1; s <= r.steps.size(); ++s) {
      h += fmt::format(" Step {} IoU | Step {} mIoU |", s, s);
      sep += "---:|---:|";
    }
    h += " Avg IoU | Avg mIoU |";
    sep += "---:|---:|";
    std::string row = fmt::format("| {} |", r.method);
    for (const auto& c : r.steps) {
      const Scores s = score(c);
      row += fmt::format(" {} | {} |", cell(s.iou), cell(s.miou));
    }
    const StepAverage avg = average_over_steps(r.steps);
    row += fmt::format(" {} | {} |", cell(avg.iou), cell(avg.miou));
    out += h + "\n" + sep + "\n" + row + "\n\n";
    // Per-class IoU per step.
    auto [ch, cs] = class_header();
    out += "| Step " + ch + " IoU | mIoU |\n|---" + cs + "---:|---:|\n";
    for (std::size_t s = 0; s < r.steps.size(); ++s) {
      const Scores sc = score(r.steps[s]);
      std::string line = fmt::format("| {} |", s + 1);
      line += class_cells(sc.per_class, classes);
      out += line + fmt::format(" {} | {} |\n", cell(sc.iou), cell(sc.miou));
    }
    std::string line = "| avg |";
    line += class_cells(avg.per_class, classes);
    out += line + fmt::format(" {} | {} |\n", cell(avg.iou), cell(avg.miou));
    line = "| pooled |";
    line += class_cells(pooled.per_class, classes);
    out += line + fmt::format(" {} | {} |\n", cell(pooled.iou), cell(pooled.miou));
  } else {
    auto [ch, cs] = class_header();
    out += "| Method " + ch + " IoU | mIoU |\n|---" + cs + "---:|---:|\n";
    std::string line = fmt::format("| {} |", r.method);
    line += class_cells(pooled.per_class, classes);
    out += line + fmt::format(" {} | {} |\n", cell(pooled.iou), cell(pooled.miou));
  }
  return out;
}

}  // namespace occwm::eval
