#include "occwm/eval/protocol.h"

#include <map>
#include <stdexcept>
#include <string>

#include "occwm/error.h"
#include "parallel.h"

namespace occwm::eval {
namespace fs = std::filesystem;

std::string_view task_name(Task t) {
  switch (t) {
    case Task::Next:
      return "next";
    case Task::Autoregressive:
      return "autoregressive";
    case Task::Files:
      return "files";
  }
  return "?";
}

std::string_view region_name(Region r) { return r == Region::View ? "view" : "whole"; }

Task parse_task(std::string_view s) {
  if (s == "next") return Task::Next;
  if (s == "autoregressive") return Task::Autoregressive;
  throw std::invalid_argument("unknown task \"" + std::string(s) +
                              "\" (choices: next, autoregressive)");
}

Region parse_region(std::string_view s) {
  if (s == "whole") return Region::Whole;
  if (s == "view") return Region::View;
  throw std::invalid_argument("unknown region \"" + std::string(s) + "\" (choices: whole, view)");
}

ProtocolSpec protocol_spec(Task t) {
  switch (t) {
    case Task::Next:
      return {1, 16, false};
    case Task::Autoregressive:
      return {6, 6, true};
    case Task::Files:
      break;
  }
  throw std::invalid_argument("the files task has no forecasting protocol");
}

void EvalResult::merge(const EvalResult& other) {
  if (steps.empty()) steps.resize(other.steps.size());
  if (!other.steps.empty() && other.steps.size() != steps.size()) {
    throw std::invalid_argument("eval: merging results with different step counts");
  }
  scenes += other.scenes;
  frames_evaluated += other.frames_evaluated;
  pooled.merge(other.pooled);
  for (std::size_t s = 0; s < other.steps.size(); ++s) steps[s].merge(other.steps[s]);
}

namespace {

std::string frame_label(const Frame& f, std::size_t pos) {
  return "frame " + std::to_string(f.index) + " (position " + std::to_string(pos) + ")";
}

void add_scored(Confusion& c, const Frame& gt, std::span<const std::uint8_t> pred, Region region,
                const std::string& name, std::size_t pos) {
  try {
    c.add(gt.labels, pred,
          region == Region::View ? std::span<const std::uint8_t>(gt.in_view)
                                 : std::span<const std::uint8_t>());
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(name + ": " + frame_label(gt, pos) + ": " + e.what());
  }
}

void require_mask(const Frame& f, std::size_t pos, const std::string& name) {
  if (f.in_view.empty()) {
    throw FormatError(name + ": " + frame_label(f, pos) +
                      " has no in-view mask; region view needs one");
  }
}

}  // namespace

void evaluate_sequence(Forecaster& f, const Sequence& seq, const ProtocolSpec& spec, Region region,
                       const std::string& name, EvalResult& into) {
  if (spec.history < 1 || spec.steps < 1) {
    throw std::invalid_argument("eval: a protocol needs at least one history frame and one step");
  }
  const auto steps = static_cast<std::size_t>(spec.steps);
  const auto history = static_cast<std::size_t>(spec.history);
  if (into.steps.empty()) into.steps.resize(steps);
  if (into.steps.size() != steps) {
    throw std::invalid_argument("eval: result has " + std::to_string(into.steps.size()) +
                                " steps, protocol " + std::to_string(steps));
  }
  const std::size_t need = history + steps;
  if (seq.frames.size() < need) {
    throw FormatError(name + ": has " + std::to_string(seq.frames.size()) +
                      " frames; the protocol (" + std::to_string(history) + " history + " +
                      std::to_string(steps) + " forecast frames) needs at least " +
                      std::to_string(need));
  }
  if (region == Region::View) {
    for (std::size_t p = history; p < need; ++p) require_mask(seq.frames[p], p, name);
  }
  if (into.task.empty()) {
    const auto same = [&](Task t) {
      const ProtocolSpec o = protocol_spec(t);
      return o.history == spec.history && o.steps == spec.steps && o.feedback == spec.feedback;
    };
    into.task = same(Task::Next)             ? "next"
                : same(Task::Autoregressive) ? "autoregressive"
                                             : "custom";
  }
  if (into.region.empty()) into.region = std::string(region_name(region));
  if (into.method.empty()) into.method = f.name();
  f.reset(seq.grid);
  for (std::size_t h = 0; h < history; ++h) {
    const Frame& fr = seq.frames[h];
    f.observe({pose_of(fr), fr.labels, fr.in_view, false});
  }
  std::vector<std::uint8_t> forecast(seq.grid.voxel_count());
  for (std::size_t s = 0; s < steps; ++s) {
    const std::size_t pos = history + s;
    const Frame& target = seq.frames[pos];
    const Pose next = pose_of(target);
    f.forecast(next, forecast);
    Confusion c;
    add_scored(c, target, forecast, region, name, pos);
    into.steps[s].merge(c);
    into.pooled.merge(c);
    ++into.frames_evaluated;
    if (s + 1 == steps) break;
    if (spec.feedback) {
      f.observe({next, forecast, {}, true});
    } else {
      f.observe({next, target.labels, target.in_view, false});
    }
  }
  ++into.scenes;
}

EvalResult evaluate_files(const ForecasterFactory& make, const std::vector<fs::path>& files,
                          Task task, Region region, const EvalOptions& opts) {
  const ProtocolSpec spec = protocol_spec(task);
  std::vector<EvalResult> parts(files.size());
  detail::parallel_for(files.size(), opts.threads, [&](std::size_t i) {
    const Sequence seq = read_sequence(files[i]);
    auto f = make();
    evaluate_sequence(*f, seq, spec, region, files[i].string(), parts[i]);
  });
  EvalResult out;
  out.task = std::string(task_name(task));
  out.region = std::string(region_name(region));
  out.method = make()->name();
  out.steps.resize(static_cast<std::size_t>(spec.steps));
  for (const auto& p : parts) out.merge(p);
  return out;
}

EvalResult score_prediction_files(const std::vector<fs::path>& pred,
                                  const std::vector<fs::path>& gt, Region region,
                                  const std::string& method, const EvalOptions& opts) {
  // Pass 1: which ground-truth file holds which scene.
  std::vector<std::string> ids(gt.size());
  detail::parallel_for(gt.size(), opts.threads,
                       [&](std::size_t i) { ids[i] = read_sequence(gt[i]).scene_id; });
  std::map<std::string, std::size_t> by_scene;
  for (std::size_t i = 0; i < gt.size(); ++i) {
    const auto [it, fresh] = by_scene.emplace(ids[i], i);
    if (!fresh) {
      throw FormatError(gt[it->second].string() + " and " + gt[i].string() +
                        ": both hold scene \"" + ids[i] + "\"");
    }
  }
  // Pass 2: score each predicted frame against its ground-truth frame.
  std::vector<EvalResult> parts(pred.size());
  std::vector<std::string> scene_of(pred.size());
  detail::parallel_for(pred.size(), opts.threads, [&](std::size_t i) {
    const std::string pname = pred[i].string();
    const Sequence p = read_sequence(pred[i]);
    const auto it = by_scene.find(p.scene_id);
    if (it == by_scene.end()) {
      throw FormatError(pname + ": scene \"" + p.scene_id + "\" has no ground-truth file");
    }
    const fs::path& gpath = gt[it->second];
    const std::string gname = gpath.string();
    const Sequence g = read_sequence(gpath);
    if (!(g.grid == p.grid)) {
      throw FormatError(pname + ": grid differs from the ground truth in " + gname);
    }
    std::map<std::uint32_t, std::size_t> gt_pos;
    for (std::size_t k = 0; k < g.frames.size(); ++k) {
      if (!gt_pos.emplace(g.frames[k].index, k).second) {
        throw FormatError(gname + ": frame index " + std::to_string(g.frames[k].index) +
                          " appears twice");
      }
    }
    std::map<std::uint32_t, bool> seen;
    for (std::size_t k = 0; k < p.frames.size(); ++k) {
      const Frame& pf = p.frames[k];
      if (!seen.emplace(pf.index, true).second) {
        throw FormatError(pname + ": frame index " + std::to_string(pf.index) + " appears twice");
      }
      const auto gp = gt_pos.find(pf.index);
      if (gp == gt_pos.end()) {
        throw FormatError(pname + ": frame index " + std::to_string(pf.index) + " of scene \"" +
                          p.scene_id + "\" has no ground-truth frame in " + gname);
      }
      const Frame& gf = g.frames[gp->second];
      if (region == Region::View) require_mask(gf, gp->second, gname);
      add_scored(parts[i].pooled, gf, pf.labels, region, pname, k);
      ++parts[i].frames_evaluated;
    }
    scene_of[i] = p.scene_id;
  });
  EvalResult out;
  out.task = std::string(task_name(Task::Files));
  out.region = std::string(region_name(region));
  out.method = method;
  std::map<std::string, bool> scenes;
  for (std::size_t i = 0; i < pred.size(); ++i) {
    out.merge(parts[i]);
    if (parts[i].frames_evaluated > 0) scenes[scene_of[i]] = true;
  }
  out.scenes = scenes.size();
  return out;
}

std::vector<fs::path> resolve_data_files(const fs::path& dir, const std::string& split,
                                         bool split_given) {
  std::error_code ec;
  std::vector<fs::path> files;
  if (fs::is_directory(dir, ec) && !split.empty() && fs::is_directory(dir / split, ec)) {
    files = list_sequence_files(dir / split);
    if (files.empty()) throw IoError((dir / split).string() + ": no .occseq files");
    return files;
  }
  if (split_given && fs::is_directory(dir, ec)) {
    throw IoError(dir.string() + ": has no split directory \"" + split + "\"");
  }
  files = list_sequence_files(dir);
  if (files.empty()) throw IoError(dir.string() + ": no .occseq files");
  return files;
}

}  // namespace occwm::eval
