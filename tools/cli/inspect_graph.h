#pragma once
// `occwm inspect --graph`: the loaded graph as JSON, every described block
// (occwm/block_description.h) through its description: its schema fields, its tensors' names
// and shapes, its child blocks. A block added with a description shows here without code in
// the inspector.
#include <nlohmann/json.hpp>

#include "occwm/model_graph.h"

namespace occwm::cli {

nlohmann::ordered_json graph_json(const ModelGraph& g);

}  // namespace occwm::cli
