// `--load map|copy`: how a command holds the model file it runs (occwm/load_options.h).
#include <string>

#include "commands.h"

namespace occwm::cli {

void add_load_option(CLI::App* cmd, std::string& mode) {
  cmd->add_option("--load", mode,
                  "map: use the model file in place (it must not change while loaded); copy: read "
                  "it into memory")
      ->check(CLI::IsMember({"map", "copy"}))
      ->capture_default_str();
}

LoadOptions load_options(const std::string& mode) {
  LoadOptions o;
  o.mode = mode == "copy" ? LoadMode::kCopy : LoadMode::kMap;
  return o;
}

}  // namespace occwm::cli
