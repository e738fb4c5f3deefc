#include "test_model_file_helpers.h"

#include <flatbuffers/idl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <cstring>
#include <memory>
#include <stdexcept>

#include "occwm/error.h"
#include "occwm/file_io.h"
#include "occwm/model_file.h"

namespace occwm::test {
namespace fs = std::filesystem;

fs::path models_dir() { return OCCWM_TEST_MODELS_DIR; }
fs::path model_path(const std::string& pv) { return models_dir() / (pv + ".occwm"); }
fs::path export_dir(const std::string& preset, const std::string& variant) {
  return models_dir() / "exports" / preset / variant;
}
std::vector<std::uint8_t> file_bytes(const fs::path& p) { return read_file_bytes(p); }

fs::path temp_path(const std::string& name) {
  return fs::temp_directory_path() / ("occwm-test-" + std::to_string(::getpid()) + "-" + name);
}

void reseal(std::vector<std::uint8_t>& file, bool has_trailer) {
  if (has_trailer) {
    if (file.size() < kModelTrailerSize) throw std::runtime_error("reseal: no trailer");
    file.erase(file.end() - static_cast<std::ptrdiff_t>(kModelTrailerSize), file.end());
  }
  append_model_trailer(file);
}

namespace {

std::unique_ptr<flatbuffers::Parser> schema_parser() {
  const auto text = read_file_bytes(OCCWM_SCHEMA_FILE);
  const std::string schema(text.begin(), text.end());
  auto p = std::make_unique<flatbuffers::Parser>();
  p->opts.strict_json = true;
  if (!p->Parse(schema.c_str())) throw std::runtime_error("schema: " + p->error_);
  return p;
}

std::uint64_t align64(std::uint64_t n) { return (n + 63) / 64 * 64; }

}  // namespace

ModelFileEditor::ModelFileEditor(std::span<const std::uint8_t> file) {
  auto p = schema_parser();
  std::string text;
  if (!flatbuffers::GenerateText(*p, file.data(), &text)) {
    throw std::runtime_error("GenerateText failed");
  }
  root = nlohmann::ordered_json::parse(text);
  const auto w = root["weights_offset"].get<std::uint64_t>();
  const auto s = root["weights_size"].get<std::uint64_t>();
  weights.assign(file.begin() + static_cast<std::ptrdiff_t>(w),
                 file.begin() + static_cast<std::ptrdiff_t>(w + s));
}

std::vector<std::uint8_t> ModelFileEditor::encode() const {
  auto p = schema_parser();
  const std::string text = root.dump();
  if (!p->Parse(text.c_str())) throw std::runtime_error("JSON -> FlatBuffer: " + p->error_);
  const auto* b = p->builder_.GetBufferPointer();
  return {b, b + p->builder_.GetSize()};
}

std::vector<std::uint8_t> ModelFileEditor::build() const {
  ModelFileEditor e = *this;
  e.root["weights_offset"] = 64;  // non-default: the field is stored, 8 bytes either way
  e.root["weights_size"] = weights.size();
  const std::uint64_t fb_size = e.encode().size();
  e.root["weights_offset"] = align64(fb_size);
  auto out = e.encode();
  if (out.size() != fb_size) throw std::runtime_error("FlatBuffer size changed");
  out.resize(static_cast<std::size_t>(align64(fb_size)), 0);
  out.insert(out.end(), weights.begin(), weights.end());
  append_model_trailer(out);
  return out;
}

int ModelFileEditor::tensor_index(const std::string& name) const {
  const auto& t = root["tensors"];
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (t[i]["name"] == name) return static_cast<int>(i);
  }
  throw std::runtime_error("no tensor " + name);
}

int run_cli(const std::string& args, std::string& output) {
  const std::string cmd = std::string("'") + OCCWM_CLI + "' " + args + " 2>&1";
  FILE* pipe = ::popen(cmd.c_str(), "r");
  if (pipe == nullptr) throw std::runtime_error("popen failed");
  output.clear();
  std::array<char, 4096> buf{};
  std::size_t n = 0;
  while ((n = std::fread(buf.data(), 1, buf.size(), pipe)) > 0) output.append(buf.data(), n);
  const int status = ::pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string load_refusal(std::span<const std::uint8_t> bytes) {
  try {
    (void)load_model_from_memory(bytes);
  } catch (const FormatError& e) {
    return e.what();
  }
  return "";
}

}  // namespace occwm::test
