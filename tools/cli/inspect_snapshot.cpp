// occwm inspect FILE.occsnap: what a session snapshot says about itself (snapshot.h), after its
// checksum and structure are verified (not its fit to any session: restoring checks that).
#include <cinttypes>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "inspect_snapshot.h"
#include "occwm/file_io.h"
#include "occwm/snapshot.h"

namespace occwm::cli {

bool is_snapshot_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char head[8] = {};
  return in.read(head, sizeof head) && std::string(head + 4, 4) == "OCSN";
}

void inspect_snapshot(const std::string& path, bool as_json) {
  const std::vector<std::uint8_t> bytes = read_file_bytes(path);
  const SnapshotInfo i = read_snapshot_info(bytes, path);
  char sum[17];
  std::snprintf(sum, sizeof sum, "%016" PRIx64, i.model_checksum);
  const nlohmann::json j = {
      {"file", path},
      {"kind", "session snapshot"},
      {"format_version", std::to_string(i.format_major) + "." + std::to_string(i.format_minor)},
      {"writer", i.writer},
      {"model", {{"name", i.model_name}, {"checksum", sum}}},
      {"world_model", i.world_model},
      {"precision", i.precision},
      {"isa", i.isa},
      {"frames_observed", i.frames_observed},
      {"world_steps", i.world_steps},
      {"history_frames", i.history_frames},
      {"state_bytes", i.state_bytes},
      {"file_bytes", i.file_bytes}};
  if (as_json) {
    std::printf("%s\n", j.dump(2).c_str());
    return;
  }
  std::printf("%s: session snapshot, format %s, written by %s\n", path.c_str(),
              j["format_version"].get<std::string>().c_str(), i.writer.c_str());
  std::printf("  model            %s (checksum %s)\n", i.model_name.c_str(), sum);
  std::printf("  session          world model %s, %s, %s\n", i.world_model ? "on" : "off",
              i.precision.c_str(), i.isa.c_str());
  std::printf("  stream           %d frames observed, %ld world steps, %d in the history\n",
              i.frames_observed, i.world_steps, i.history_frames);
  std::printf("  size             %.2f MB (state %.2f MB uncompressed)\n",
              static_cast<double>(i.file_bytes) / 1e6, static_cast<double>(i.state_bytes) / 1e6);
}

}  // namespace occwm::cli
