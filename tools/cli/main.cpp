// occwm: the command-line tool (synthetic benchmark, statistics, rendering, evaluation).
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <cstdio>
#include <exception>

#include "commands.h"

int main(int argc, char** argv) {
  // stdout carries data (tables, JSON); logs and progress go to stderr, so that
  // `occwm bench --json > report.json` and the like stay parseable.
  spdlog::set_default_logger(spdlog::stderr_color_mt("occwm-cli"));
  CLI::App app{"occwm: occupancy world model tools and runtime"};
  app.require_subcommand(1);
  bool verbose = false;
  app.add_flag("-v,--verbose", verbose, "Verbose logging");
  app.set_version_flag("--version", "occwm " OCCWM_VERSION_STRING);
  occwm::cli::register_synth(app);
  occwm::cli::register_stats(app);
  occwm::cli::register_render(app);
  occwm::cli::register_eval(app);
  occwm::cli::register_convert(app);
  occwm::cli::register_inspect(app);
  occwm::cli::register_predict(app);
  occwm::cli::register_bench(app);
  app.parse_complete_callback(
      [&] { spdlog::set_level(verbose ? spdlog::level::debug : spdlog::level::info); });
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "occwm: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
