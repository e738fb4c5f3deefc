// occwm convert: reference export directory (model.json + safetensors) -> one .occwm model file.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>

#include "commands.h"
#include "occwm/convert/convert.h"
#include "occwm/error.h"
#include "occwm/file_io.h"
#include "occwm/model_file.h"

namespace occwm::cli {
namespace {

namespace fs = std::filesystem;

struct ConvertArgs {
  std::string export_dir;
  std::string out;
  std::string provenance;
  convert::ConvertOptions options;
  bool dry_run = false;
};

std::int64_t parameter_count(const ModelFileLayout& l) {
  std::int64_t n = 0;
  for (const auto& t : l.tensors) {
    std::int64_t e = 1;
    for (auto d : t.shape) e *= d;
    n += e;
  }
  return n;
}

void run_convert(ConvertArgs a) {
  if (a.out.empty() && !a.dry_run) throw std::invalid_argument("convert: --out is required");
  if (!a.out.empty() && fs::path(a.out).extension() != kModelFileExtension) {
    throw std::invalid_argument("convert: " + a.out + ": model files end in .occwm");
  }
  if (!a.provenance.empty()) {
    const auto bytes = read_file_bytes(a.provenance);
    a.options.provenance_json.assign(bytes.begin(), bytes.end());
  }
  const auto t0 = std::chrono::steady_clock::now();
  const auto bytes = convert::convert_export(a.export_dir, a.options);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  // convert_export has already loaded the result once; this gives the summary.
  const ModelFile f = open_model_file_from_memory(bytes);
  if (!a.dry_run) write_file_atomic(a.out, bytes);
  std::printf(
      "%s %s -> %s: %s, %zu tensors, %lld parameters, %zu bytes, checksum %016llx (%.0f ms)\n",
      a.dry_run ? "dry run:" : "converted", a.export_dir.c_str(),
      a.out.empty() ? "(nothing written)" : a.out.c_str(), f.graph.info.name.c_str(),
      f.layout.tensors.size(), static_cast<long long>(parameter_count(f.layout)), bytes.size(),
      static_cast<unsigned long long>(f.graph.info.checksum), ms);
}

}  // namespace

void register_convert(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "convert", "Convert a reference export (model.json + safetensors) into a .occwm model file");
  auto a = std::make_shared<ConvertArgs>();
  cmd->add_option("export_dir", a->export_dir, "Export directory written by occwm.export")
      ->required();
  cmd->add_option("-o,--out", a->out, "Output model file (.occwm)");
  cmd->add_option("--name", a->options.name, "Model name (default <preset>-<variant>)");
  cmd->add_option("--description", a->options.description, "One-line description");
  cmd->add_option("--licence", a->options.licence, "Licence of the weights (default unspecified)");
  cmd->add_option("--provenance", a->provenance,
                  "JSON file whose object is merged over model.json's provenance (dataset, "
                  "split, command, metrics, ...)");
  cmd->add_flag("--dry-run", a->dry_run, "Convert and check, but write nothing");
  cmd->callback([a] { run_convert(*a); });
}

}  // namespace occwm::cli
