// Logging of the runtime (spdlog logger "occwm", stderr). It logs only outside the step path:
// model loading and session creation. Default level: warn (the C API starts silent).
#pragma once

namespace occwm {

enum class LogLevel : int { kTrace = 0, kDebug, kInfo, kWarn, kError, kCritical, kOff };

void set_log_level(LogLevel level) noexcept;
LogLevel log_level() noexcept;

}  // namespace occwm
