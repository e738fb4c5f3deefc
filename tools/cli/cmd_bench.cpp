// occwm bench: latency of the runtime.
// Placeholder registration until the command lands (it adds no subcommand).
#include "commands.h"

namespace occwm::cli {

void register_bench(CLI::App& /*app*/) {}

}  // namespace occwm::cli
