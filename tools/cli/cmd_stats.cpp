#include "commands.h"

namespace occwm::cli {

void register_stats(CLI::App& app) {
  auto* cmd = app.add_subcommand("stats", "(not yet implemented)");
  cmd->callback([] { throw std::runtime_error("stats: not implemented yet"); });
}

}  // namespace occwm::cli
