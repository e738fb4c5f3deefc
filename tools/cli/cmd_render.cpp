#include "commands.h"

namespace occwm::cli {

void register_render(CLI::App& app) {
  auto* cmd = app.add_subcommand("render", "(not yet implemented)");
  cmd->callback([] { throw std::runtime_error("render: not implemented yet"); });
}

}  // namespace occwm::cli
