#pragma once
// Each occwm subcommand registers itself on the CLI11 app. A command's callback throws on
// failure; main() turns any exception into a message on stderr and a non-zero exit code.
#include <CLI/CLI.hpp>

namespace occwm::cli {

void register_synth(CLI::App& app);
void register_stats(CLI::App& app);
void register_render(CLI::App& app);
void register_eval(CLI::App& app);
void register_convert(CLI::App& app);
void register_inspect(CLI::App& app);
void register_predict(CLI::App& app);
void register_bench(CLI::App& app);

}  // namespace occwm::cli
