// The bench's agreement checks: before its timings count, each engine's first forecast is
// compared with the PyTorch reference's (classes, and codes for a token world model).
#pragma once

#include <filesystem>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "occwm/model.h"
#include "occwm/sequence.h"
#include "occwm/session.h"

namespace occwm::bench {

// The runtime's check-point forecast (runtime_bench.h) against the outputs the PyTorch side
// wrote into `dir` (check_classes.bin, check_codes.bin): {classes_agree, codes_agree, against}.
nlohmann::json runtime_check(const std::shared_ptr<const Model>& model, const Sequence& seq,
                             const std::filesystem::path& dir, Precision precision);

// One line on stderr: info when classes (and codes) agree on >= 99.9 %, else a warning.
void log_check(const std::string& engine, const nlohmann::json& check);

}  // namespace occwm::bench
