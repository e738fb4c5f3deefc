// The runtime's spdlog logger (not registered globally, so it never clashes with the host's).
#pragma once

#include <spdlog/logger.h>

namespace occwm::engine {

spdlog::logger& logger();

}  // namespace occwm::engine
