#include "occwm/model.h"

#include <algorithm>
#include <stdexcept>
#include <utility>

#include "engine/log.h"
#include "engine/prepared.h"
#include "occwm/model_graph.h"

namespace occwm {

Model::Model(std::shared_ptr<const ModelGraph> graph)
    : graph_(std::move(graph)),
      prep_(std::make_unique<const engine::Prepared>(engine::prepare(*graph_))) {}

Model::~Model() = default;

std::shared_ptr<const Model> Model::from_graph(std::shared_ptr<const ModelGraph> graph) {
  if (!graph) throw std::invalid_argument("Model::from_graph: null graph");
  std::shared_ptr<const Model> m(new Model(std::move(graph)));
  const ModelGraph& g = m->graph();
  engine::logger().info("model '{}' (preset {}): tokenizer {}x{}x{} -> {}x{} tokens{}{}",
                        g.info.name, g.info.preset, g.tokenizer.grid[0], g.tokenizer.grid[1],
                        g.tokenizer.grid[2], g.tokenizer.token_hw[0], g.tokenizer.token_hw[1],
                        g.has_world_model ? ", world model " : ", no world model",
                        g.has_world_model ? g.world.variant : std::string());
  return m;
}

bool Model::world_model_by_default() const noexcept { return prep_->world_by_default(); }
const ModelGraph& Model::graph() const noexcept { return *graph_; }
const ModelInfo& Model::info() const noexcept { return graph_->info; }
bool Model::has_world_model() const noexcept { return graph_->has_world_model; }
bool Model::uses_pose() const noexcept { return prep_->has_world && prep_->world.uses_pose; }

int Model::voxel_count() const noexcept { return prep_->tok.gx * prep_->tok.gy * prep_->tok.gz; }

int Model::token_count() const noexcept { return prep_->tok.hx * prep_->tok.hy; }

int Model::codebook_size() const noexcept { return prep_->tok.codes; }

int Model::num_classes() const noexcept { return prep_->tok.classes; }

HeadKind Model::head_kind() const noexcept {
  return prep_->has_aligned ? HeadKind::kAligned
         : prep_->has_geo   ? HeadKind::kGeometry
                            : HeadKind::kTokens;
}

int Model::history_window() const noexcept { return prep_->has_world ? prep_->world.window : 0; }

int Model::receptive_field() const noexcept {
  if (!prep_->has_world) return 0;
  const engine::WorldP& w = prep_->world;
  int frames = 0;
  for (const auto* stack : {&w.encoder, &w.decoder}) {
    for (const engine::LayerP& l : *stack) {
      const auto& s = l.spatio;
      frames += std::max(s.lng.conv1.kt + s.lng.conv2.kt, s.shrt.conv1.kt + s.shrt.conv2.kt) - 2;
      frames += l.temporal.attn.window - 1;
    }
  }
  return frames;
}

}  // namespace occwm
