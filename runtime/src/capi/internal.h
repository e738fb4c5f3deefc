// Internal to the runtime and its tests: a C handle around an existing C++ model.
#pragma once

#include <memory>

#include "occwm/model.h"
#include "occwm/occwm.h"

namespace occwm {

// The returned handle shares the model; free it with occwm_model_free.
occwm_model* wrap_model_for_c(std::shared_ptr<const Model> model);

}  // namespace occwm
