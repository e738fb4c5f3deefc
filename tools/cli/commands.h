#pragma once
// Each occwm subcommand registers itself on the CLI11 app. A command's callback throws on
// failure; main() turns any exception into a message on stderr and a non-zero exit code.
#include <CLI/CLI.hpp>

#include <string>

#include "occwm/load_options.h"

namespace occwm::cli {

void register_synth(CLI::App& app);
void register_stats(CLI::App& app);
void register_render(CLI::App& app);
void register_eval(CLI::App& app);
void register_convert(CLI::App& app);
void register_inspect(CLI::App& app);
void register_predict(CLI::App& app);
void register_bench(CLI::App& app);

// `--load map|copy` (how the model file is held: load_options.h) on the commands that run a model.
void add_load_option(CLI::App* cmd, std::string& mode);
LoadOptions load_options(const std::string& mode);

}  // namespace occwm::cli
