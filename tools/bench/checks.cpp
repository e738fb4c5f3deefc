#include "checks.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cstdint>
#include <fstream>
#include <stdexcept>
#include <vector>

#include "occwm/model_graph.h"
#include "runtime_bench.h"

namespace occwm::bench {

namespace fs = std::filesystem;

namespace {

template <typename T>
std::vector<T> read_raw(const fs::path& p, std::size_t n) {
  std::vector<T> v(n);
  std::ifstream in(p, std::ios::binary);
  in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(n * sizeof(T)));
  if (!in || in.gcount() != static_cast<std::streamsize>(n * sizeof(T)))
    throw std::runtime_error("bench: " + p.string() + ": expected " +
                             std::to_string(n * sizeof(T)) + " bytes");
  return v;
}

template <typename A, typename B>
double agreement(const std::vector<A>& a, const std::vector<B>& b) {
  std::size_t same = 0;
  for (std::size_t i = 0; i < a.size(); ++i) same += static_cast<long long>(a[i]) == b[i] ? 1 : 0;
  return a.empty() ? 1.0 : static_cast<double>(same) / static_cast<double>(a.size());
}

}  // namespace

nlohmann::json runtime_check(const std::shared_ptr<const Model>& model, const Sequence& seq,
                             const fs::path& dir, Precision precision) {
  const bool aligned = model->graph().has_aligned, geo = model->graph().has_geo_head;
  const auto rt = runtime_check_forecast(model, seq, precision);
  nlohmann::json c;
  c["classes_agree"] =
      agreement(rt.labels, read_raw<std::uint8_t>(dir / "check_classes.bin", rt.labels.size()));
  if (!geo && !aligned)
    c["codes_agree"] =
        agreement(rt.tokens, read_raw<std::int32_t>(dir / "check_codes.bin", rt.tokens.size()));
  c["against"] = aligned ? "PyTorch AlignedWorld.step over the exact history warp"
                 : geo   ? "PyTorch geometry head (warp of the history, head)"
                         : "PyTorch forward_full over the window";
  return c;
}

void log_check(const std::string& engine, const nlohmann::json& c) {
  const double classes = c["classes_agree"].get<double>();
  const std::string codes =
      c.contains("codes_agree")
          ? fmt::format("codes {:.3f} %, ", 100 * c["codes_agree"].get<double>())
          : std::string();
  const bool ok = classes >= 0.999 && (!c.contains("codes_agree") || c["codes_agree"] >= 0.999);
  const std::string line = fmt::format("bench: check {}: {}classes {:.3f} % agree with {}", engine,
                                       codes, 100 * classes, c["against"].get<std::string>());
  if (ok) {
    spdlog::info("{}", line);
  } else {
    spdlog::warn("{} (below 99.9 %)", line);
  }
}

}  // namespace occwm::bench
