#include "occwm/synth/dataset.h"

#include <omp.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <system_error>

#include <nlohmann/json.hpp>

#include "occwm/file_io.h"
#include "occwm/synth/rng.h"

namespace occwm::synth {
namespace fs = std::filesystem;

SplitSizes split_sizes(const std::string& split) {
  if (split == "tiny") return {4, 2};
  if (split == "mini") return {64, 16};
  if (split == "full") return {537, 137};
  throw std::runtime_error("synth: unknown split '" + split + "' (expected tiny, mini or full)");
}

std::vector<ScenePlan> plan_split(const std::string& split, std::uint64_t seed) {
  const SplitSizes sizes = split_sizes(split);
  static constexpr RoomType kDeck[10] = {
      RoomType::Office, RoomType::Office, RoomType::Bedroom, RoomType::Bedroom, RoomType::Living,
      RoomType::Living, RoomType::Dining, RoomType::Kitchen, RoomType::Meeting, RoomType::Lounge};
  std::vector<ScenePlan> out;
  int number = 0;
  for (const std::string part : {"train", "val"}) {
    const int n = part == "train" ? sizes.train : sizes.val;
    std::vector<RoomType> types;
    for (int block = 0; static_cast<int>(types.size()) < n; ++block) {
      RoomType deck[10];
      std::copy(std::begin(kDeck), std::end(kDeck), deck);
      Rng rng(derive_seed(seed, part + "/room_types", static_cast<std::uint64_t>(block)));
      for (int i = 9; i > 0; --i) std::swap(deck[i], deck[rng.uniform_int(0, i)]);
      types.insert(types.end(), std::begin(deck), std::end(deck));
    }
    for (int i = 0; i < n; ++i) {
      ScenePlan p;
      char name[32];
      std::snprintf(name, sizeof name, "scene_%04d", number++);
      p.scene_id = name;
      p.part = part;
      p.seed = derive_seed(seed, part, static_cast<std::uint64_t>(i));
      p.type = types[static_cast<std::size_t>(i)];
      p.file = part + "/" + p.scene_id + kSequenceExtension;
      out.push_back(std::move(p));
    }
  }
  return out;
}

DatasetResult write_dataset(const fs::path& out, const DatasetOptions& opts,
                            const ProgressFn& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<ScenePlan> plans = plan_split(opts.split, opts.seed);
  if (!opts.only_part.empty()) {
    if (opts.only_part != "train" && opts.only_part != "val") {
      throw std::runtime_error("synth: unknown part \"" + opts.only_part + "\" (train or val)");
    }
    std::erase_if(plans, [&](const ScenePlan& p) { return p.part != opts.only_part; });
  }
  if (opts.scene.frames < 1) throw std::runtime_error("synth: --frames must be at least 1");
  scene_voxel_size(opts.scene);  // throws on a scene voxel that does not divide 0.08 m
  // Fail early, before any work, when the output directory cannot be written.
  for (const char* part : {"train", "val"}) {
    std::error_code ec;
    fs::create_directories(out / part, ec);
    if (ec) {
      throw std::runtime_error("synth: cannot create output directory " + (out / part).string() +
                               ": " + ec.message());
    }
  }
  try {
    const fs::path probe = out / ".occwm_synth_write_test";
    write_file_atomic(probe, std::string_view("ok"));
    fs::remove(probe);
  } catch (const std::exception& e) {
    throw std::runtime_error("synth: output directory " + out.string() +
                             " is not writable: " + e.what());
  }

  const int total = static_cast<int>(plans.size());
  int done = 0;
  std::uintmax_t bytes = 0;
  std::exception_ptr first_error;
  std::mutex mu;
  WriteOptions wo;
  wo.zstd_level = opts.zstd_level;
  const int threads = opts.threads > 0 ? opts.threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
  for (int i = 0; i < total; ++i) {
    {
      std::lock_guard<std::mutex> lock(mu);
      if (first_error) continue;
    }
    try {
      const ScenePlan& p = plans[static_cast<std::size_t>(i)];
      const Sequence seq = generate_scene(p.seed, p.scene_id, p.part, opts.scene, p.type);
      const auto encoded = encode_sequence(seq, wo);
      write_file_atomic(out / p.file, encoded);
      std::lock_guard<std::mutex> lock(mu);
      bytes += encoded.size();
      ++done;
      if (progress) progress(done, total);
    } catch (...) {
      std::lock_guard<std::mutex> lock(mu);
      if (!first_error) first_error = std::current_exception();
    }
  }
  if (first_error) std::rethrow_exception(first_error);

  nlohmann::ordered_json index;
  index["generator"] = "occwm-synth";
  index["generator_version"] = kGeneratorVersion;
  index["description"] = describe(opts.scene);
  index["split"] = opts.split;
  index["seed"] = opts.seed;
  index["settings"] = {{"frames", opts.scene.frames},
                       {"grid", opts.scene.yaw_aligned_grid ? "yaw" : "world"},
                       {"lattice", opts.scene.shared_lattice ? "shared" : "frame"},
                       {"scene_voxel_m", std::round(opts.scene.scene_voxel * 1e6) / 1e6},
                       {"grid_ahead_m", opts.scene.grid_ahead},
                       {"rays", {opts.scene.rays_x, opts.scene.rays_y}},
                       {"max_range_m", opts.scene.max_range},
                       {"max_incidence_deg", opts.scene.max_incidence_deg},
                       {"voxel_size_m", std::round(static_cast<double>(kVoxelSize) * 1e6) / 1e6},
                       {"grid_dims", {kGridX, kGridY, kGridZ}},
                       {"zstd_level", opts.zstd_level}};
  if (const auto& ob = opts.scene.observer; !ob.ground_truth()) {
    // Only for an observer: ground-truth indexes stay as they were.
    nlohmann::ordered_json o = {{"kind", std::string(observer_name(ob.kind))},
                                {"odometry_drift", ob.drift}};
    if (ob.kind == ObserverKind::Mono) o["mono_error_scale"] = ob.mono.error_scale;
    if (ob.drift) {
      o["drift_translation_m"] = ob.drift_opts.translation_m;
      o["drift_yaw_deg"] = ob.drift_opts.yaw_deg;
      o["drift_tilt_deg"] = ob.drift_opts.tilt_deg;
    }
    index["settings"]["observer"] = o;
  }
  if (opts.scene.people) {
    index["settings"]["people"] = {{"max_people", opts.scene.people_opts.max_people},
                                   {"nominal_gap_s", TrajectoryOptions{}.nominal_gap_s}};
  }
  for (const char* part : {"train", "val"}) {
    nlohmann::ordered_json list = nlohmann::ordered_json::array();
    for (const auto& p : plans) {
      if (p.part != part) continue;
      list.push_back({{"scene_id", p.scene_id},
                      {"file", p.file},
                      {"seed", p.seed},
                      {"room_type", std::string(room_type_name(p.type))}});
    }
    index[part] = std::move(list);
  }
  write_file_atomic(out / "index.json", index.dump(2) + "\n");

  DatasetResult r;
  r.scenes = total;
  r.bytes = bytes;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace occwm::synth
