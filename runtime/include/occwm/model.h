// An immutable, executable RoboOccWorld model: a verified ModelGraph plus the weights re-packed
// for the kernels. Create once, share (std::shared_ptr<const Model>) with any number of
// Sessions in any number of threads; nothing in it changes after construction.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>

#include "occwm/load_options.h"
#include "occwm/model_info.h"

namespace occwm {

// The block IR a model executes (occwm/model_graph.h: an in-tree header, not installed).
struct ModelGraph;

namespace engine {
struct Prepared;
}

// What turns a model's world-model output (or its warp) into voxel labels.
enum class HeadKind : int {
  kTokens = 0,    // the paper's variants: forecast tokens decoded by the tokenizer
  kGeometry = 1,  // roboocc-geo: a geometry head over the warped history (geo_head)
  kAligned = 2,   // roboocc-aligned: the voxel head over the vote's prior (no tokenizer)
};

class Model {
 public:
  // Loads and verifies a .occwm file (model_file.h). Throws FormatError / IoError, or
  // std::invalid_argument when the graph is valid but outside what this runtime executes.
  // opts.mode kCopy reads the file into memory instead of mapping it (load_options.h).
  static std::shared_ptr<const Model> load(const std::filesystem::path& path,
                                           const LoadOptions& opts = {});
  static std::shared_ptr<const Model> load_from_memory(std::span<const std::uint8_t> bytes);
  // Wraps a graph built elsewhere (the loader, a converter, a test). Throws
  // std::invalid_argument when the graph is inconsistent or unsupported.
  static std::shared_ptr<const Model> from_graph(std::shared_ptr<const ModelGraph> graph);

  ~Model();
  Model(const Model&) = delete;
  Model& operator=(const Model&) = delete;

  // The graph (for the in-tree tools: converter, inspector; needs occwm/model_graph.h).
  [[nodiscard]] const ModelGraph& graph() const noexcept;
  [[nodiscard]] const ModelInfo& info() const noexcept;
  [[nodiscard]] bool has_world_model() const noexcept;
  [[nodiscard]] bool uses_pose() const noexcept;
  // What SessionParams::world_model left unset resolves to: whether the model's forecast needs
  // its world model (false for a geometry head without token input, and without a world model).
  [[nodiscard]] bool world_model_by_default() const noexcept;
  // 60 * 60 * 36 for the paper's grid; labels are flat (x * Y + y) * Z + z.
  [[nodiscard]] int voxel_count() const noexcept;
  [[nodiscard]] int token_count() const noexcept;  // 30 * 30, flat x * 30 + y
  [[nodiscard]] int codebook_size() const noexcept;
  [[nodiscard]] int num_classes() const noexcept;
  [[nodiscard]] HeadKind head_kind() const noexcept;
  // Frames of history a world step attends to (attn_window W); 0 without a world model.
  [[nodiscard]] int history_window() const noexcept;
  // How many past frames can influence a forecast at all: the sum over the world model's blocks
  // of their look-back (W - 1 per attention block, k_t1 - 1 + k_t2 - 1 of the longer branch per
  // HSTA block). A stream's forecast at frame t equals a full recompute over frames
  // t - receptive_field() .. t; older frames have no effect. 0 without a world model.
  [[nodiscard]] int receptive_field() const noexcept;

  // Runtime internals (the packed weights), for the engine.
  [[nodiscard]] const engine::Prepared& prepared() const noexcept { return *prep_; }

 private:
  explicit Model(std::shared_ptr<const ModelGraph> graph);
  std::shared_ptr<const ModelGraph> graph_;
  std::unique_ptr<const engine::Prepared> prep_;
};

}  // namespace occwm
