#include "engine/log.h"

#include <spdlog/sinks/stdout_color_sinks.h>

#include <memory>

#include "occwm/runtime_log.h"

namespace occwm {
namespace engine {

spdlog::logger& logger() {
  static const std::shared_ptr<spdlog::logger> log = [] {
    auto l = std::make_shared<spdlog::logger>(
        "occwm", std::make_shared<spdlog::sinks::stderr_color_sink_mt>());
    l->set_level(spdlog::level::warn);
    return l;
  }();
  return *log;
}

}  // namespace engine

void set_log_level(LogLevel level) noexcept {
  try {
    engine::logger().set_level(static_cast<spdlog::level::level_enum>(static_cast<int>(level)));
  } catch (...) {
  }
}

LogLevel log_level() noexcept {
  try {
    return static_cast<LogLevel>(static_cast<int>(engine::logger().level()));
  } catch (...) {
    return LogLevel::kOff;
  }
}

}  // namespace occwm
