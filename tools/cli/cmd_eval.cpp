#include "commands.h"

namespace occwm::cli {

void register_eval(CLI::App& app) {
  auto* cmd = app.add_subcommand("eval", "(not yet implemented)");
  cmd->callback([] { throw std::runtime_error("eval: not implemented yet"); });
}

}  // namespace occwm::cli
