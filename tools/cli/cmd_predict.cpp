// occwm predict: forecasts of a sequence with a model.
// Placeholder registration until the command lands (it adds no subcommand).
#include "commands.h"

namespace occwm::cli {

void register_predict(CLI::App& /*app*/) {}

}  // namespace occwm::cli
