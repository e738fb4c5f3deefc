// Loading a model file: map (or copy) the bytes, check the layout, read both graphs and the
// metadata, and finally the checksum. The only way to a ModelGraph.
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <new>
#include <string>

#include "format/model_file/internal.h"
#include "occwm/error.h"
#include "occwm/model_file.h"

namespace occwm {
namespace {

using detail::fbm::Model;

[[noreturn]] void fail(const std::string& name, const std::string& what) {
  throw FormatError(name + ": " + what);
}

std::string str(const flatbuffers::String* s) { return s == nullptr ? std::string() : s->str(); }

void read_metadata(const std::string& name, const Model& m, ModelGraph& g, ModelFileMetadata& x) {
  const auto* md = m.metadata();
  if (md == nullptr) fail(name, "metadata is missing");
  const std::string w = name + ": metadata";
  ModelInfo& info = g.info;
  info.name = str(md->name());
  if (info.name.empty()) throw FormatError(w + ": model name is empty");
  info.description = str(md->description());
  info.licence = str(md->licence());
  info.preset = str(md->preset());
  if (md->provenance() != nullptr) info.provenance_json = str(md->provenance()->json());
  x.converter = str(md->converter());
  x.export_format_version = md->export_format_version();

  const auto* grid = md->grid();
  if (grid == nullptr || grid->dims() == nullptr || grid->dims()->size() != 3) {
    throw FormatError(w + ": grid spec is missing or not 3-dimensional");
  }
  for (flatbuffers::uoffset_t i = 0; i < 3; ++i) {
    info.grid[i] = grid->dims()->Get(i);
    if (info.grid[i] != g.tokenizer.grid[i]) {
      throw FormatError(w + ": grid dimension " + std::to_string(i) + " = " +
                        std::to_string(info.grid[i]) + " differs from the tokenizer's " +
                        std::to_string(g.tokenizer.grid[i]));
    }
  }
  info.voxel_size = grid->voxel_size();
  if (!std::isfinite(info.voxel_size) || !(info.voxel_size > 0.0f) || info.voxel_size > 100.0f) {
    throw FormatError(w + ": voxel size " + std::to_string(info.voxel_size) +
                      " is not a positive length");
  }
  x.grid_axes = str(grid->axes());

  const auto* classes = md->classes();
  const int n = g.tokenizer.num_classes;
  if (classes == nullptr || classes->size() != static_cast<flatbuffers::uoffset_t>(n)) {
    throw FormatError(w + ": class table must have " + std::to_string(n) +
                      " entries (the tokenizer's num_classes)");
  }
  for (flatbuffers::uoffset_t i = 0; i < classes->size(); ++i) {
    const auto* c = classes->Get(i);
    const std::string cw = w + ": class " + std::to_string(i);
    if (c->id() != i)
      throw FormatError(cw + ": id " + std::to_string(c->id()) + ", expected " + std::to_string(i));
    if (str(c->name()).empty()) throw FormatError(cw + ": name is empty");
    if (c->rgb() == nullptr || c->rgb()->size() != 3)
      throw FormatError(cw + ": rgb needs 3 values");
    ClassInfo ci;
    ci.id = c->id();
    ci.name = c->name()->str();
    for (flatbuffers::uoffset_t k = 0; k < 3; ++k) ci.rgb[k] = c->rgb()->Get(k);
    info.classes.push_back(std::move(ci));
  }
  x.unknown_label = md->unknown_label();
  if (x.unknown_label != g.tokenizer.unknown_label) {
    throw FormatError(w + ": unknown_label " + std::to_string(x.unknown_label) +
                      " differs from the tokenizer's " + std::to_string(g.tokenizer.unknown_label));
  }

  if (const auto* pe = md->pose_encoding(); pe != nullptr) {
    x.pose_name = str(pe->name());
    x.pose_definition = str(pe->definition());
    x.pose_dim = pe->dim();
    x.pose_used = pe->used_by_world_model();
    if (pe->fields() != nullptr) {
      for (const auto* f : *pe->fields()) x.pose_fields.push_back(f->str());
    }
    if (pe->identity() != nullptr)
      x.pose_identity.assign(pe->identity()->begin(), pe->identity()->end());
  }
  x.max_history = md->max_history();
  if (g.has_world_model) {
    const WorldModelGraph& wm = g.world;
    if (wm.uses_pose) {
      if (x.pose_name != wm.pose_encoding || x.pose_dim != wm.pose_dim || !x.pose_used) {
        throw FormatError(w + ": pose encoding \"" + detail::printable(x.pose_name) + "\" (" +
                          std::to_string(x.pose_dim) + ") differs from the world model's \"" +
                          wm.pose_encoding + "\" (" + std::to_string(wm.pose_dim) + ")");
      }
    }
    if (x.max_history != wm.attn_window) {
      throw FormatError(w + ": max_history " + std::to_string(x.max_history) +
                        " differs from the world model's attention window " +
                        std::to_string(wm.attn_window));
    }
  } else if (x.max_history != 0) {
    throw FormatError(w + ": max_history is set but the file has no world model");
  }
}

ModelFile decode(std::span<const std::uint8_t> bytes, std::shared_ptr<const void> storage,
                 const std::string& name) {
  detail::Layout layout;
  const Model& m = detail::check_layout(bytes, name, layout);
  ModelFile out;
  ModelGraph& g = out.graph;
  detail::GraphReader reader(name, layout.tensors);
  g.has_aligned = m.aligned() != nullptr;
  if (g.has_aligned) {
    if (layout.version_major == 1 && layout.version_minor < 3) {
      throw FormatError(name + ": an aligned world model needs model format 1.3, the file says " +
                        std::to_string(layout.version_major) + "." +
                        std::to_string(layout.version_minor));
    }
    if (layout.version_major == kModelFormatMajor && layout.version_minor > kModelFormatMinor) {
      throw FormatError(name + ": its aligned world model is of model format 1." +
                        std::to_string(layout.version_minor) + ", this reader knows up to 1." +
                        std::to_string(kModelFormatMinor) + " (update occwm)");
    }
    if (m.tokenizer() != nullptr) fail(name, "an aligned world model has no tokenizer block");
    if (m.world_model() == nullptr) fail(name, "the aligned block needs a world model");
    if (m.geo_head() != nullptr) fail(name, "an aligned model has no geometry head");
    g.has_tokenizer = false;
    g.tokenizer = detail::read_aligned_grid(reader, m.aligned());
    g.has_world_model = true;
    g.world = detail::read_world_model(reader, m.world_model(), g.tokenizer, true);
    g.aligned = detail::read_aligned_head(reader, m.aligned(), g.tokenizer, g.world.dim);
    if (g.aligned.gate_power > 0.0f && layout.version_major == 1 && layout.version_minor < 4) {
      throw FormatError(name +
                        ": the aligned model's residual gate needs model format 1.4, the "
                        "file says 1." +
                        std::to_string(layout.version_minor));
    }
  } else {
    g.tokenizer = detail::read_tokenizer(reader, m.tokenizer());
    g.has_world_model = m.world_model() != nullptr;
    if (g.has_world_model) g.world = detail::read_world_model(reader, m.world_model(), g.tokenizer);
  }
  g.has_geo_head = m.geo_head() != nullptr;
  if (g.has_geo_head) {
    if (layout.version_major == 1 && layout.version_minor < 1) {
      throw FormatError(name + ": a geometry head needs model format 1.1, the file says " +
                        std::to_string(layout.version_major) + "." +
                        std::to_string(layout.version_minor));
    }
    if (!g.has_world_model) throw FormatError(name + ": a geometry head needs a world model");
    g.geo = detail::read_geo_head(reader, m.geo_head(), g.tokenizer);
    if (g.geo.uses_format_1_2() && layout.version_major == 1 && layout.version_minor < 2) {
      throw FormatError(name +
                        ": the geometry head's history / soft prior need model format 1.2, "
                        "the file says 1." +
                        std::to_string(layout.version_minor));
    }
    // A head written by a newer minor may carry fields this reader would silently ignore.
    if (layout.version_major == kModelFormatMajor && layout.version_minor > kModelFormatMinor) {
      throw FormatError(name + ": its geometry head is of model format 1." +
                        std::to_string(layout.version_minor) + ", this reader knows up to 1." +
                        std::to_string(kModelFormatMinor) + " (update occwm)");
    }
  }
  reader.check_all_used();
  read_metadata(name, m, g, out.metadata);
  g.info.format_major = layout.version_major;
  g.info.format_minor = layout.version_minor;

  // The checksum last: every structural check above also runs on a damaged file.
  const std::size_t body = bytes.size() - kModelTrailerSize;
  std::uint64_t stored = 0;
  std::memcpy(&stored, bytes.data() + body + 8, 8);
  g.info.checksum = verify_checksum(name, bytes.first(body), stored);

  ModelFileLayout& l = out.layout;
  l.file_size = bytes.size();
  l.flatbuffer_size = layout.weights_offset;
  l.weights_offset = layout.weights_offset;
  l.weights_size = layout.weights_size;
  for (std::size_t i = 0; i < layout.tensors.size(); ++i) {
    const auto& t = layout.tensors[i];
    l.tensors.push_back(
        {t.name, detail::dtype_name(t.dtype), t.shape, t.offset, t.size, layout.sources[i]});
  }
  g.storage = std::move(storage);
  return out;
}

struct Mapping {
  void* addr = nullptr;
  std::size_t size = 0;
  Mapping(const Mapping&) = delete;
  Mapping& operator=(const Mapping&) = delete;
  Mapping(void* a, std::size_t n) : addr(a), size(n) {}
  ~Mapping() {
    if (addr != nullptr) ::munmap(addr, size);
  }
};

struct AlignedBytes {
  std::uint8_t* data = nullptr;
  explicit AlignedBytes(std::size_t n)
      : data(static_cast<std::uint8_t*>(::operator new(n, std::align_val_t(kModelAlignment)))) {}
  AlignedBytes(const AlignedBytes&) = delete;
  AlignedBytes& operator=(const AlignedBytes&) = delete;
  ~AlignedBytes() { ::operator delete(data, std::align_val_t(kModelAlignment)); }
};

// Opens a regular, non-empty file for reading; returns the descriptor and sets `size`.
int open_regular(const std::filesystem::path& path, std::size_t& size) {
  const std::string name = path.string();
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw IoError(name + ": cannot open (" + std::strerror(errno) + ")");
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const int e = errno;
    ::close(fd);
    throw IoError(name + ": cannot stat (" + std::strerror(e) + ")");
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    throw IoError(name + ": not a regular file");
  }
  size = static_cast<std::size_t>(st.st_size);
  if (size == 0) {
    ::close(fd);
    fail(name, "truncated: the file is empty");
  }
  return fd;
}

std::shared_ptr<const Mapping> map_file(const std::filesystem::path& path) {
  const std::string name = path.string();
  std::size_t size = 0;
  const int fd = open_regular(path, size);
  // The whole file is read at once anyway (the checksum): populate the mapping in one go.
  int flags = MAP_PRIVATE;
#ifdef MAP_POPULATE
  flags |= MAP_POPULATE;
#endif
  void* addr = ::mmap(nullptr, size, PROT_READ, flags, fd, 0);
  const int e = errno;
  ::close(fd);
  if (addr == MAP_FAILED) throw IoError(name + ": cannot map (" + std::strerror(e) + ")");
  return std::make_shared<const Mapping>(addr, size);
}

// The whole file read into 64-byte aligned memory owned by the model (LoadMode::kCopy).
std::shared_ptr<const AlignedBytes> read_file(const std::filesystem::path& path,
                                              std::size_t& size) {
  const std::string name = path.string();
  const int fd = open_regular(path, size);
  auto bytes = std::make_shared<AlignedBytes>(size);
  std::size_t done = 0;
  while (done < size) {
    const ::ssize_t n = ::read(fd, bytes->data + done, size - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int e = errno;
      ::close(fd);
      if (n == 0)
        fail(name, "truncated while reading: " + std::to_string(done) + " of " +
                       std::to_string(size) + " bytes");
      throw IoError(name + ": cannot read (" + std::strerror(e) + ")");
    }
    done += static_cast<std::size_t>(n);
  }
  ::close(fd);
  return bytes;
}

}  // namespace

ModelFile open_model_file(const std::filesystem::path& path, const LoadOptions& opts) {
  if (opts.mode == LoadMode::kCopy) {
    std::size_t size = 0;
    auto bytes = read_file(path, size);
    return decode({bytes->data, size}, bytes, path.string());
  }
  auto map = map_file(path);
  const std::span<const std::uint8_t> bytes(static_cast<const std::uint8_t*>(map->addr), map->size);
  return decode(bytes, map, path.string());
}

ModelFile open_model_file_from_memory(std::span<const std::uint8_t> bytes) {
  const std::string name = "<memory>";
  if (bytes.empty()) fail(name, "truncated: the buffer is empty");
  auto copy = std::make_shared<const AlignedBytes>(bytes.size());
  std::memcpy(copy->data, bytes.data(), bytes.size());
  return decode({copy->data, bytes.size()}, copy, name);
}

ModelGraph load_model(const std::filesystem::path& path, const LoadOptions& opts) {
  return std::move(open_model_file(path, opts).graph);
}

ModelGraph load_model_from_memory(std::span<const std::uint8_t> bytes) {
  return std::move(open_model_file_from_memory(bytes).graph);
}

}  // namespace occwm
