// occwm convert: reference export -> .occwm model file.
// Placeholder registration until the command lands (it adds no subcommand).
#include "commands.h"

namespace occwm::cli {

void register_convert(CLI::App& /*app*/) {}

}  // namespace occwm::cli
