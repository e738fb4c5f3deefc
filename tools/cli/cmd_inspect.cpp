// occwm inspect: metadata, blocks and tensors of a .occwm file.
// Placeholder registration until the command lands (it adds no subcommand).
#include "commands.h"

namespace occwm::cli {

void register_inspect(CLI::App& /*app*/) {}

}  // namespace occwm::cli
