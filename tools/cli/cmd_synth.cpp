#include "commands.h"

namespace occwm::cli {

void register_synth(CLI::App& app) {
  auto* cmd = app.add_subcommand("synth", "(not yet implemented)");
  cmd->callback([] { throw std::runtime_error("synth: not implemented yet"); });
}

}  // namespace occwm::cli
