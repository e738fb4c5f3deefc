#include "occwm/eval/protocol.h"

#include <algorithm>
#include <map>
#include <stdexcept>
#include <string>

#include "occwm/classes.h"
#include "occwm/error.h"
#include "occwm/eval/baselines.h"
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

std::string_view region_name(Region r) {
  switch (r) {
    case Region::View:
      return "view";
    case Region::Unseen:
      return "unseen";
    case Region::Dynamic:
      return "dynamic";
    case Region::Whole:
      break;
  }
  return "whole";
}

Task parse_task(std::string_view s) {
  if (s == "next") return Task::Next;
  if (s == "autoregressive") return Task::Autoregressive;
  throw std::invalid_argument("unknown task \"" + std::string(s) +
                              "\" (choices: next, autoregressive)");
}

Region parse_region(std::string_view s) {
  if (s == "whole") return Region::Whole;
  if (s == "view") return Region::View;
  if (s == "unseen") return Region::Unseen;
  if (s == "dynamic") return Region::Dynamic;
  throw std::invalid_argument("unknown region \"" + std::string(s) +
                              "\" (choices: whole, view, unseen, dynamic)");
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
  windows += other.windows;
  frames_evaluated += other.frames_evaluated;
  pooled.merge(other.pooled);
  for (std::size_t s = 0; s < other.steps.size(); ++s) steps[s].merge(other.steps[s]);
}

namespace {

std::string frame_label(const Frame& f, std::size_t pos) {
  return "frame " + std::to_string(f.index) + " (position " + std::to_string(pos) + ")";
}

// mask: the region's voxels (region unseen: the caller's mask; view: the frame's in-view mask).
void add_scored(Confusion& c, const Frame& gt, std::span<const std::uint8_t> pred, Region region,
                const std::string& name, std::size_t pos,
                std::span<const std::uint8_t> unseen = {}) {
  try {
    c.add(gt.labels, pred,
          region == Region::View ? std::span<const std::uint8_t>(gt.in_view)
          : region == Region::Unseen || region == Region::Dynamic
              ? unseen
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

void check_stride(int stride) {
  if (stride < 0) {
    throw std::invalid_argument(
        "eval: the window stride must be >= 0 (0: the protocol's default), not " +
        std::to_string(stride));
  }
}

void check_spec(const ProtocolSpec& spec) {
  if (spec.history < 1 || spec.steps < 1) {
    throw std::invalid_argument("eval: a protocol needs at least one history frame and one step");
  }
}

void require_frames(std::size_t frames, const ProtocolSpec& spec, const std::string& name) {
  const auto need = static_cast<std::size_t>(spec.frames_needed());
  if (frames < need) {
    throw FormatError(name + ": has " + std::to_string(frames) + " frames; the protocol (" +
                      std::to_string(spec.history) + " history + " + std::to_string(spec.steps) +
                      " forecast frames) needs at least " + std::to_string(need));
  }
}

// "next" | "autoregressive" when the spec is one of those protocols, else "custom".
std::string spec_task_name(const ProtocolSpec& spec) {
  const auto same = [&](Task t) {
    const ProtocolSpec o = protocol_spec(t);
    return o.history == spec.history && o.steps == spec.steps && o.feedback == spec.feedback;
  };
  return same(Task::Next) ? "next" : same(Task::Autoregressive) ? "autoregressive" : "custom";
}

// Sizes `into`'s steps for the spec (or checks them) and fills an empty task, region or method.
void prepare_result(EvalResult& into, const ProtocolSpec& spec, Region region,
                    const Forecaster& f) {
  const auto steps = static_cast<std::size_t>(spec.steps);
  if (into.steps.empty()) into.steps.resize(steps);
  if (into.steps.size() != steps) {
    throw std::invalid_argument("eval: result has " + std::to_string(into.steps.size()) +
                                " steps, protocol " + std::to_string(steps));
  }
  if (into.task.empty()) into.task = spec_task_name(spec);
  if (into.region.empty()) into.region = std::string(region_name(region));
  if (into.method.empty()) into.method = f.name();
}

void require_window(const Sequence& seq, std::size_t start, const ProtocolSpec& spec, Region region,
                    const std::string& name) {
  const auto need = static_cast<std::size_t>(spec.frames_needed());
  if (start == 0) require_frames(seq.frames.size(), spec, name);
  if (start > seq.frames.size() || seq.frames.size() - start < need) {
    throw FormatError(name + ": the window at frame position " + std::to_string(start) + " (" +
                      std::to_string(need) + " frames) runs past the sequence's " +
                      std::to_string(seq.frames.size()) + " frames");
  }
  if (region == Region::View) {
    for (std::size_t p = start + static_cast<std::size_t>(spec.history); p < start + need; ++p) {
      require_mask(seq.frames[p], p, name);
    }
  }
}

}  // namespace

void unseen_mask(const GridSpec& grid, std::span<const std::span<const std::uint8_t>> history,
                 std::span<const Mat4> history_grid_to_world, const Mat4& target_grid_to_world,
                 std::span<std::uint8_t> mask) {
  const std::size_t n = grid.voxel_count();
  if (mask.size() != n || history.size() != history_grid_to_world.size()) {
    throw std::invalid_argument("eval: unseen mask sizes do not match the grid");
  }
  std::fill(mask.begin(), mask.end(), std::uint8_t{1});
  std::vector<std::uint8_t> warped(n);
  for (std::size_t h = 0; h < history.size(); ++h) {
    // pose_warp fills unknown and outside with the fill label; warp a known/unknown map instead.
    std::vector<std::uint8_t> known(n);
    if (history[h].size() != n) throw std::invalid_argument("eval: unseen mask: history size");
    for (std::size_t v = 0; v < n; ++v) known[v] = history[h][v] == kUnknown ? 0 : 1;
    pose_warp(grid, known, history_grid_to_world[h], target_grid_to_world, warped);
    for (std::size_t v = 0; v < n; ++v) {
      if (warped[v] != 0) mask[v] = 0;
    }
  }
}

void dynamic_mask(const GridSpec& grid, std::span<const std::span<const std::uint8_t>> history,
                  std::span<const Mat4> history_grid_to_world, std::span<const std::uint8_t> target,
                  const Mat4& target_grid_to_world, std::span<std::uint8_t> mask) {
  const std::size_t n = grid.voxel_count();
  if (mask.size() != n || target.size() != n || history.size() != history_grid_to_world.size()) {
    throw std::invalid_argument("eval: dynamic mask sizes do not match the grid");
  }
  for (std::size_t v = 0; v < n; ++v) mask[v] = target[v] == kPerson ? 1 : 0;
  std::vector<std::uint8_t> person(n), warped(n);
  for (std::size_t h = 0; h < history.size(); ++h) {
    if (history[h].size() != n) throw std::invalid_argument("eval: dynamic mask: history size");
    bool any = false;
    for (std::size_t v = 0; v < n; ++v) {
      person[v] = history[h][v] == kPerson ? 1 : 0;
      any = any || person[v] != 0;
    }
    if (!any) continue;
    pose_warp(grid, person, history_grid_to_world[h], target_grid_to_world, warped);
    for (std::size_t v = 0; v < n; ++v) mask[v] = mask[v] | warped[v];
  }
}

int default_stride(const ProtocolSpec& spec) {
  check_spec(spec);
  return spec.feedback ? spec.frames_needed() : spec.steps;
}

std::vector<std::size_t> window_starts(std::size_t frames, const ProtocolSpec& spec, int stride,
                                       const std::string& name) {
  check_spec(spec);
  check_stride(stride);
  require_frames(frames, spec, name);
  const auto step = static_cast<std::size_t>(stride > 0 ? stride : default_stride(spec));
  const auto need = static_cast<std::size_t>(spec.frames_needed());
  std::vector<std::size_t> starts;
  for (std::size_t s = 0; s + need <= frames; s += step) starts.push_back(s);
  return starts;
}

void evaluate_window(Forecaster& f, const Sequence& seq, std::size_t start,
                     const ProtocolSpec& spec, Region region, const std::string& name,
                     EvalResult& into) {
  check_spec(spec);
  prepare_result(into, spec, region, f);
  require_window(seq, start, spec, region, name);
  const auto steps = static_cast<std::size_t>(spec.steps);
  const std::size_t first = start + static_cast<std::size_t>(spec.history);  // first target
  f.use_classes(seq.classes.empty() ? default_classes() : seq.classes);
  f.reset(seq.grid);
  // The observed history frames (positions), for regions unseen and dynamic.
  std::vector<std::size_t> observed;
  for (std::size_t h = start; h < first; ++h) {
    const Frame& fr = seq.frames[h];
    f.observe({observed_pose_of(fr), observed_labels(fr), fr.in_view, false});
    observed.push_back(h);
  }
  std::vector<std::uint8_t> forecast(seq.grid.voxel_count());
  std::vector<std::uint8_t> unseen;  // the region's mask (unseen or dynamic)
  if (region == Region::Unseen || region == Region::Dynamic) unseen.resize(seq.grid.voxel_count());
  for (std::size_t s = 0; s < steps; ++s) {
    const std::size_t pos = first + s;
    const Frame& target = seq.frames[pos];
    const Pose next = observed_pose_of(target);
    f.forecast(next, forecast);
    if (region == Region::Unseen) {
      std::vector<std::span<const std::uint8_t>> hist;
      std::vector<Mat4> poses;
      for (std::size_t h : observed) {
        hist.push_back(observed_labels(seq.frames[h]));
        poses.push_back(seq.frames[h].grid_to_world);
      }
      unseen_mask(seq.grid, hist, poses, target.grid_to_world, unseen);
    } else if (region == Region::Dynamic) {
      std::vector<std::span<const std::uint8_t>> hist;
      std::vector<Mat4> poses;
      for (std::size_t h : observed) {
        hist.push_back(seq.frames[h].labels);
        poses.push_back(seq.frames[h].grid_to_world);
      }
      dynamic_mask(seq.grid, hist, poses, target.labels, target.grid_to_world, unseen);
    }
    Confusion c(class_count(seq));
    add_scored(c, target, forecast, region, name, pos, unseen);
    into.steps[s].merge(c);
    into.pooled.merge(c);
    ++into.frames_evaluated;
    if (s + 1 == steps) break;
    if (spec.feedback) {
      f.observe({next, forecast, {}, true});
    } else {
      f.observe({next, observed_labels(target), target.in_view, false});
      observed.push_back(pos);
    }
  }
  ++into.windows;
}

void evaluate_sequence(Forecaster& f, const Sequence& seq, const ProtocolSpec& spec, Region region,
                       const std::string& name, EvalResult& into) {
  evaluate_window(f, seq, 0, spec, region, name, into);
  ++into.scenes;
}

namespace {

// One scene of evaluate_files: its first window, or every sliding window in order.
void evaluate_scene(Forecaster& f, const Sequence& seq, const ProtocolSpec& spec, Region region,
                    const EvalOptions& opts, const std::string& name, EvalResult& into) {
  if (!opts.sliding) {
    evaluate_sequence(f, seq, spec, region, name, into);
    return;
  }
  for (const std::size_t start : window_starts(seq.frames.size(), spec, opts.stride, name)) {
    evaluate_window(f, seq, start, spec, region, name, into);
  }
  ++into.scenes;
}

}  // namespace

EvalResult evaluate_files(const ForecasterFactory& make, const std::vector<fs::path>& files,
                          Task task, Region region, const EvalOptions& opts) {
  const ProtocolSpec spec = protocol_spec(task);
  if (opts.sliding) check_stride(opts.stride);  // a bad stride fails before any file is read
  std::vector<EvalResult> parts(files.size());
  detail::parallel_for(files.size(), opts.threads, [&](std::size_t i) {
    const Sequence seq = read_sequence(files[i]);
    auto f = make();
    evaluate_scene(*f, seq, spec, region, opts, files[i].string(), parts[i]);
  });
  EvalResult out;
  out.task = std::string(task_name(task));
  out.region = std::string(region_name(region));
  out.method = make()->name();
  out.sliding = opts.sliding;
  out.window_stride = opts.sliding ? (opts.stride > 0 ? opts.stride : default_stride(spec)) : 0;
  out.steps.resize(static_cast<std::size_t>(spec.steps));
  for (const auto& p : parts) out.merge(p);  // file order: independent of the threads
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
    if (class_count(g) != class_count(p)) {
      throw FormatError(pname + ": its class table has " + std::to_string(class_count(p)) +
                        " classes, the ground truth's in " + gname + " " +
                        std::to_string(class_count(g)));
    }
    parts[i].pooled = Confusion(class_count(g));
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
      if (region == Region::Unseen || region == Region::Dynamic) {
        throw std::invalid_argument("eval: region " + std::string(region_name(region)) +
                                    " needs the protocol's history (--model/--baseline), not "
                                    "--pred files");
      }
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
