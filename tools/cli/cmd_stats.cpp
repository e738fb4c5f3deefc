// occwm stats: dataset statistics beside the real Occ-ScanNet ones.
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "commands.h"
#include "occwm/error.h"
#include "occwm/eval/stats.h"
#include "occwm/sequence.h"

namespace occwm::cli {
namespace {

namespace fs = std::filesystem;

struct StatsArgs {
  std::string dir;
  bool json = false;
  int threads = 0;
};

void run_stats(const StatsArgs& a) {
  const fs::path dir = a.dir;
  std::error_code ec;
  std::vector<std::pair<std::string, fs::path>> splits;
  if (fs::is_directory(dir, ec)) {
    for (const char* s : {"train", "val"}) {
      if (fs::is_directory(dir / s, ec)) splits.emplace_back(s, dir / s);
    }
  }
  std::vector<std::pair<std::string, eval::DatasetStats>> per_split;
  eval::DatasetStats total;
  if (splits.empty()) {
    const auto files = list_sequence_files(dir);
    if (files.empty()) throw IoError(dir.string() + ": no .occseq files");
    total = eval::compute_stats_files(files, a.threads);
  } else {
    std::size_t n = 0;
    for (const auto& [name, path] : splits) {
      const auto files = list_sequence_files(path);
      n += files.size();
      per_split.emplace_back(name, eval::compute_stats_files(files, a.threads));
      total.merge(per_split.back().second);
    }
    if (n == 0) throw IoError(dir.string() + ": no .occseq files in its split directories");
  }
  if (a.json) {
    nlohmann::json j = eval::to_json(total);
    if (!per_split.empty()) {
      auto sp = nlohmann::json::object();
      for (const auto& [name, st] : per_split) sp[name] = eval::to_json(st);
      j["splits"] = sp;
    }
    std::printf("%s\n", j.dump(2).c_str());
    return;
  }
  auto columns = per_split;
  columns.emplace_back(per_split.empty() ? dir.filename().string() : std::string("total"), total);
  if (columns.back().first.empty()) columns.back().first = "data";
  std::printf("%s", eval::to_markdown(columns).c_str());
}

}  // namespace

void register_stats(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "stats", "Dataset statistics (DIR with train/ and val/, a directory of .occseq, or a file)");
  auto a = std::make_shared<StatsArgs>();
  cmd->add_option("dir", a->dir, "Data directory or sequence file")->required();
  cmd->add_flag("--json", a->json, "Print one JSON object instead of a markdown table");
  cmd->add_option("--threads", a->threads, "Reader threads (0 = all cores)")
      ->check(CLI::NonNegativeNumber);
  cmd->callback([a] { run_stats(*a); });
}

}  // namespace occwm::cli
