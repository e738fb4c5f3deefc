// `occwm bench`'s orchestration: loads the model, decides which engines run beside the runtime
// (and says why the others do not), prepares the scene and the ONNX export, sweeps the thread
// counts, checks each engine's first forecast against the reference and assembles the report
// (report.h prints it). Logs progress on stderr; returns the report, prints nothing.
#pragma once

#include <nlohmann/json.hpp>

#include "plan.h"

namespace occwm::bench {

// Throws std::runtime_error (a plan the model cannot run, an engine that fails) and the
// loader's errors.
nlohmann::json run_bench(const BenchPlan& plan);

}  // namespace occwm::bench
