#pragma once
// The evaluation protocols (docs/metrics.md):
// - next (paper, next-state): the first 17 frames of each scene, 16 teacher-forced forecasts:
//   frame t+1 from the ground-truth frames 0..t and the pose of t+1, t = 0..15.
// - autoregressive: the first 6 ground-truth frames (0..5) are observed, then 6 steps forecast
//   frames 6..11, each step's forecast fed back as the newest history frame.
// - files: forecasts stored as sequence files, scored against ground-truth files matched by
//   scene_id and Frame::index.
// Confusion counts are accumulated over the whole set (per step too) and scored with
// occwm::score(); region "view" counts only voxels inside the target frame's in_view mask.
// Frames are taken in file order (the sequence's frames vector). Methods are fed each frame's
// observation channel (observed labels and believed poses, sequence format 1.2; the ground truth
// where a frame has none), including the believed pose of the frame to forecast; forecasts are
// scored against the ground-truth labels.
// Sliding windows (EvalOptions::sliding): instead of only the first window (frames
// 0..need-1, need = history + steps) of each scene, every window starting at 0, stride,
// 2 stride, ... that fits in the scene, each evaluated from a freshly reset forecaster exactly as
// if it were a sequence of its own (the reference occwm.evaluate --sliding).
#include <cstddef>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "occwm/eval/forecaster.h"
#include "occwm/metrics.h"
#include "occwm/sequence.h"

namespace occwm::eval {

enum class Task { Next, Autoregressive, Files };
// whole: every voxel the ground truth knows; view: inside the target frame's in-view mask;
// unseen: target voxels that no observed history frame of the window knows (each history frame's
// observation warped into the target grid through the true grid poses, nearest voxel): what
// geometry alone cannot reach. Unseen needs the protocol's history (not --pred files).
// dynamic: voxels a person occupies in the target frame or in any observed history frame of the
// window (their ground truth, warped into the target grid through the true poses).
enum class Region { Whole, View, Unseen, Dynamic };

std::string_view task_name(Task t);
std::string_view region_name(Region r);
Task parse_task(std::string_view s);  // "next" | "autoregressive"; throws invalid_argument
// "whole" | "view" | "unseen" | "dynamic"; throws invalid_argument
Region parse_region(std::string_view s);

// mask[v] = 1 where no history frame knows the target voxel v: each history frame's labels
// (255 unknown) resampled into the target grid (nearest voxel, through the grid poses) are
// unknown or outside. Sizes: every labels span and mask have grid.voxel_count() values.
void unseen_mask(const GridSpec& grid, std::span<const std::span<const std::uint8_t>> history,
                 std::span<const Mat4> history_grid_to_world, const Mat4& target_grid_to_world,
                 std::span<std::uint8_t> mask);

// mask[v] = 1 where the target's ground truth is a person or a history frame's ground truth,
// resampled into the target grid (nearest voxel, through the grid poses), is one.
void dynamic_mask(const GridSpec& grid, std::span<const std::span<const std::uint8_t>> history,
                  std::span<const Mat4> history_grid_to_world, std::span<const std::uint8_t> target,
                  const Mat4& target_grid_to_world, std::span<std::uint8_t> mask);

// History frames observed from ground truth before the first forecast, forecast steps, and
// whether each forecast is fed back (autoregressive) or replaced by ground truth (teacher forcing).
struct ProtocolSpec {
  int history = 1;
  int steps = 16;
  bool feedback = false;
  [[nodiscard]] int frames_needed() const { return history + steps; }
};

ProtocolSpec protocol_spec(Task t);  // Next: {1, 16, false}; Autoregressive: {6, 6, true}

// The window stride used for stride 0: teacher forcing, `steps` (so each frame after the first
// `history` ones is forecast once; next: 16); autoregressive (feedback), history + steps (disjoint
// windows; 12).
int default_stride(const ProtocolSpec& spec);

// The first frame of every sliding window of a scene of `frames` frames: 0, stride, 2 stride, ...
// up to frames - need (the reference's range(0, frames - need + 1, stride)); stride 0 means
// default_stride(spec). Throws invalid_argument for stride < 0 and FormatError (naming `name`)
// when the scene is shorter than one window.
std::vector<std::size_t> window_starts(std::size_t frames, const ProtocolSpec& spec, int stride,
                                       const std::string& name = "the sequence");

struct EvalResult {
  std::string task;    // "next" | "autoregressive" | "files"
  std::string region;  // "whole" | "view"
  std::string method;  // forecaster name, or what was scored for "files"
  std::size_t scenes = 0;
  std::size_t windows = 0;  // protocol windows evaluated (one per scene unless sliding)
  std::size_t frames_evaluated = 0;
  bool sliding = false;
  int window_stride = 0;                // the stride used with sliding (never 0 then); 0 without
  Confusion pooled;                     // all forecasts
  std::vector<Confusion> steps;         // per forecast step (size spec.steps); empty for "files"
  void merge(const EvalResult& other);  // adds counts; steps sizes must match
};

struct EvalOptions {
  int threads = 0;       // 0: OpenMP default
  bool sliding = false;  // every window on a stride, not only the first (evaluate_files)
  int stride = 0;        // with sliding; 0: default_stride(); must be >= 0
};

// Runs the protocol on one in-memory sequence with the given forecaster and adds the counts to
// `into` (whose steps must have spec.steps entries, or be empty to be sized here; an empty task,
// region or method is filled in). `name` labels
// errors (a file path). Throws FormatError when the scene has too few frames or (region view) a
// target frame has no in-view mask.
void evaluate_sequence(Forecaster& f, const Sequence& seq, const ProtocolSpec& spec, Region region,
                       const std::string& name, EvalResult& into);

// The same for the window of frames start..start+need-1 (positions in `seq`, which errors name):
// resets the forecaster and counts one window, no scene. evaluate_sequence is the window at 0
// plus one scene.
void evaluate_window(Forecaster& f, const Sequence& seq, std::size_t start,
                     const ProtocolSpec& spec, Region region, const std::string& name,
                     EvalResult& into);

// Reads and evaluates each file (in parallel over files, one forecaster per scene from the
// factory): its first window, or with opts.sliding every window_starts() window, in order.
// `scenes` counts the files, `windows` the windows. Errors (unreadable file, too few frames,
// missing masks) propagate naming the file; when several files fail, the first in the given order
// is reported.
EvalResult evaluate_files(const ForecasterFactory& make,
                          const std::vector<std::filesystem::path>& files, Task task, Region region,
                          const EvalOptions& opts = {});

// Scores forecast files against ground-truth files: each predicted sequence is matched to the
// ground-truth sequence with the same scene_id and each predicted frame to the ground-truth frame
// with the same Frame::index; only predicted frames are scored. Throws (naming the files) when
// a scene or frame has no ground truth, a scene_id or frame index is repeated, the grids differ,
// or region view finds a ground-truth frame without a mask.
EvalResult score_prediction_files(const std::vector<std::filesystem::path>& pred,
                                  const std::vector<std::filesystem::path>& gt, Region region,
                                  const std::string& method, const EvalOptions& opts = {});

// Files to evaluate for `--data DIR [--split S]`: DIR/S/*.occseq when DIR/S is a directory;
// otherwise DIR's own *.occseq (or DIR itself, a file) -- unless split_given, in which case a
// missing DIR/S is an error. Throws when no file is found.
std::vector<std::filesystem::path> resolve_data_files(const std::filesystem::path& dir,
                                                      const std::string& split, bool split_given);

}  // namespace occwm::eval
