// Model::load*: the model file loader (model_file.h) followed by Model::from_graph.
#include <stdexcept>

#include "occwm/model.h"

#if __has_include("occwm/model_file.h") && !defined(OCCWM_NO_MODEL_FILE)
#include "occwm/model_file.h"
#define OCCWM_HAVE_MODEL_FILE 1
#endif

namespace occwm {

#if defined(OCCWM_HAVE_MODEL_FILE)
std::shared_ptr<const Model> Model::load(const std::filesystem::path& path,
                                         const LoadOptions& opts) {
  return from_graph(std::make_shared<const ModelGraph>(load_model(path, opts)));
}

std::shared_ptr<const Model> Model::load_from_memory(std::span<const std::uint8_t> bytes) {
  return from_graph(std::make_shared<const ModelGraph>(load_model_from_memory(bytes)));
}
#else
std::shared_ptr<const Model> Model::load(const std::filesystem::path&, const LoadOptions&) {
  throw std::runtime_error("Model::load: this build has no model file loader");
}

std::shared_ptr<const Model> Model::load_from_memory(std::span<const std::uint8_t>) {
  throw std::runtime_error("Model::load_from_memory: this build has no model file loader");
}
#endif

}  // namespace occwm
