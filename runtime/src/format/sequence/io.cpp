#include <algorithm>
#include <cmath>
#include <set>
#include <string>

#include <spdlog/spdlog.h>

#include "engine/log.h"
#include "format/sequence/trailer.h"
#include "format/zstd_codec.h"
#include "occseq_generated.h"
#include "occwm/classes.h"
#include "occwm/error.h"
#include "occwm/file_io.h"
#include "occwm/sequence.h"

namespace occwm {
namespace fs = std::filesystem;

namespace {

// Bounds that keep a hostile file from asking for absurd allocations.
constexpr int kMaxDim = 1024;
constexpr std::size_t kMaxVoxels = std::size_t{1} << 26;
constexpr std::size_t kMaxFrames = 100000;

[[noreturn]] void fail(const std::string& name, const std::string& what) {
  throw FormatError(name + ": " + what);
}

std::string frame_ctx(const std::string& name, std::size_t i) {
  return name + ": frame " + std::to_string(i);
}

void check_grid(const GridSpec& g, const std::string& name) {
  for (int d : g.dims) {
    if (d < 1 || d > kMaxDim) {
      fail(name, "grid dimension " + std::to_string(d) + " outside 1.." + std::to_string(kMaxDim));
    }
  }
  if (g.voxel_count() > kMaxVoxels) fail(name, "grid has too many voxels");
  if (!(g.voxel_size > 0.0f) || !(g.voxel_size < 100.0f)) {
    fail(name, "voxel size " + std::to_string(g.voxel_size) + " is not a positive length");
  }
}

void check_frame(const Frame& f, const GridSpec& g, int classes, std::size_t i,
                 const std::string& name) {
  const std::string ctx = frame_ctx(name, i);
  if (f.labels.size() != g.voxel_count()) {
    throw FormatError(ctx + ": labels have " + std::to_string(f.labels.size()) +
                      " voxels, grid needs " + std::to_string(g.voxel_count()));
  }
  const std::string range = " is not 0.." + std::to_string(classes - 1) + " or 255";
  const auto invalid = [classes](std::uint8_t v) { return !is_valid_label(v, classes); };
  const auto bad = std::find_if(f.labels.begin(), f.labels.end(), invalid);
  if (bad != f.labels.end()) {
    throw FormatError(ctx + ": label " + std::to_string(*bad) + " at voxel " +
                      std::to_string(bad - f.labels.begin()) + range);
  }
  if (!f.in_view.empty() && f.in_view.size() != g.voxel_count()) {
    throw FormatError(ctx + ": in-view mask has " + std::to_string(f.in_view.size()) +
                      " voxels, grid needs " + std::to_string(g.voxel_count()));
  }
  if (!f.observed.empty()) {
    if (f.observed.size() != g.voxel_count()) {
      throw FormatError(ctx + ": observed labels have " + std::to_string(f.observed.size()) +
                        " voxels, grid needs " + std::to_string(g.voxel_count()));
    }
    const auto bad_obs = std::find_if(f.observed.begin(), f.observed.end(), invalid);
    if (bad_obs != f.observed.end()) {
      throw FormatError(ctx + ": observed label " + std::to_string(*bad_obs) + " at voxel " +
                        std::to_string(bad_obs - f.observed.begin()) + range);
    }
  }
  if (f.observed_cam_to_world.has_value() != f.observed_grid_to_world.has_value()) {
    throw FormatError(ctx +
                      ": an observed pose needs both observed_cam_to_world and "
                      "observed_grid_to_world");
  }
  if (f.observed_cam_to_world) {
    if (auto p = rigid_transform_problem(*f.observed_cam_to_world); !p.empty()) {
      throw FormatError(ctx + ": observed_cam_to_world is not a rigid transform: " + p);
    }
    if (auto p = rigid_transform_problem(*f.observed_grid_to_world); !p.empty()) {
      throw FormatError(ctx + ": observed_grid_to_world is not a rigid transform: " + p);
    }
  }
  if (!(f.time_s == -1.0 || (std::isfinite(f.time_s) && f.time_s >= 0.0))) {
    throw FormatError(ctx + ": time " + std::to_string(f.time_s) +
                      " s is neither -1 (not recorded) nor a finite time >= 0");
  }
  if (auto p = rigid_transform_problem(f.cam_to_world); !p.empty()) {
    throw FormatError(ctx + ": cam_to_world is not a rigid transform: " + p);
  }
  if (auto p = rigid_transform_problem(f.grid_to_world); !p.empty()) {
    throw FormatError(ctx + ": grid_to_world is not a rigid transform: " + p);
  }
  const Intrinsics& k = f.intrinsics;
  const bool finite =
      std::isfinite(k.fx) && std::isfinite(k.fy) && std::isfinite(k.cx) && std::isfinite(k.cy);
  if (!finite || !(k.fx > 0.0f) || !(k.fy > 0.0f) || k.width <= 0 || k.height <= 0 ||
      k.width > 100000 || k.height > 100000) {
    throw FormatError(ctx + ": intrinsics are not a valid pinhole camera");
  }
}

Mat4 read_mat4(const flatbuffers::Vector<float>* v, const std::string& ctx, const char* field) {
  if (v == nullptr) throw FormatError(ctx + ": missing " + field);
  if (v->size() != 16) {
    throw FormatError(ctx + ": " + field + " has " + std::to_string(v->size()) +
                      " values, expected 16");
  }
  Mat4 m{};
  for (flatbuffers::uoffset_t i = 0; i < 16; ++i) m[i] = v->Get(i);
  return m;
}

std::vector<std::uint8_t> read_blob(const fbs::VoxelBlob* b, std::size_t raw_size,
                                    const std::string& what) {
  if (b->data() == nullptr) throw FormatError(what + ": no data");
  if (b->raw_size() != raw_size) {
    throw FormatError(what + ": declares " + std::to_string(b->raw_size()) + " bytes, expected " +
                      std::to_string(raw_size));
  }
  std::span<const std::uint8_t> data(b->data()->data(), b->data()->size());
  switch (b->compression()) {
    case fbs::Compression::None:
      if (data.size() != raw_size) {
        throw FormatError(what + ": holds " + std::to_string(data.size()) + " bytes, expected " +
                          std::to_string(raw_size));
      }
      return {data.begin(), data.end()};
    case fbs::Compression::Zstd:
      return detail::zstd_decompress(data, raw_size, what);
  }
  throw FormatError(what + ": unknown compression " +
                    std::to_string(static_cast<int>(b->compression())));
}

flatbuffers::Offset<fbs::VoxelBlob> write_blob(flatbuffers::FlatBufferBuilder& fb,
                                               std::span<const std::uint8_t> raw, int level) {
  const auto packed = detail::zstd_compress(raw, level);
  auto data = fb.CreateVector(packed);
  return fbs::CreateVoxelBlob(fb, fbs::Compression::Zstd, static_cast<std::uint32_t>(raw.size()),
                              data);
}

}  // namespace

std::vector<ClassInfo> default_classes() {
  std::vector<ClassInfo> out;
  for (const auto& c : kClassTable) out.push_back({c.id, std::string(c.name), c.rgb});
  return out;
}

std::vector<ClassInfo> classes_with_person() {
  auto out = default_classes();
  out.push_back({kPersonClass.id, std::string(kPersonClass.name), kPersonClass.rgb});
  return out;
}

int class_count(const std::vector<ClassInfo>& classes) {
  if (classes.empty()) return kNumClasses;
  int n = 0;
  for (const auto& c : classes) n = std::max(n, static_cast<int>(c.id) + 1);
  return n;
}

int class_count(const Sequence& seq) { return class_count(seq.classes); }

void validate_sequence(const Sequence& seq, const std::string& name) {
  check_grid(seq.grid, name);
  if (seq.frames.size() > kMaxFrames) fail(name, "too many frames");
  std::set<int> ids;
  for (const auto& c : seq.classes) {
    if (!ids.insert(c.id).second) fail(name, "class id " + std::to_string(c.id) + " repeated");
    if (c.id >= kMaxClasses) {
      fail(name, "class id " + std::to_string(c.id) + " beyond the " + std::to_string(kMaxClasses) +
                     " classes readers support");
    }
  }
  const int classes = class_count(seq);
  for (std::size_t i = 0; i < seq.frames.size(); ++i) {
    check_frame(seq.frames[i], seq.grid, classes, i, name);
  }
}

std::vector<std::uint8_t> encode_sequence(const Sequence& seq, const WriteOptions& opts) {
  validate_sequence(seq, "<sequence being written>");
  flatbuffers::FlatBufferBuilder fb(1 << 20);
  std::vector<flatbuffers::Offset<fbs::ClassInfo>> classes;
  const auto& table = seq.classes.empty() ? default_classes() : seq.classes;
  // Every child object is created in its own statement, in a fixed order, so the byte layout
  // does not depend on the compiler's argument evaluation order; occwm/sequence.py builds the
  // same layout, and the cross-language tests compare bytes.
  for (const auto& c : table) {
    const auto rgb = fb.CreateVector(c.rgb.data(), c.rgb.size());
    const auto name = fb.CreateString(c.name);
    classes.push_back(fbs::CreateClassInfo(fb, c.id, name, rgb));
  }
  std::vector<flatbuffers::Offset<fbs::Frame>> frames;
  const bool observation = std::any_of(seq.frames.begin(), seq.frames.end(),
                                       [](const Frame& f) { return uses_format_1_2(f); });
  for (const auto& f : seq.frames) {
    auto labels = write_blob(fb, f.labels, opts.zstd_level);
    flatbuffers::Offset<fbs::VoxelBlob> in_view;
    if (!f.in_view.empty()) in_view = write_blob(fb, detail::pack_bits(f.in_view), opts.zstd_level);
    auto c2w = fb.CreateVector(f.cam_to_world.data(), 16);
    auto g2w = fb.CreateVector(f.grid_to_world.data(), 16);
    const auto& k = f.intrinsics;
    auto intr = fbs::CreateIntrinsics(fb, k.fx, k.fy, k.cx, k.cy, k.width, k.height);
    // The observation channel (1.2) after the ground truth's objects, in this order.
    flatbuffers::Offset<fbs::VoxelBlob> observed;
    if (!f.observed.empty()) observed = write_blob(fb, f.observed, opts.zstd_level);
    flatbuffers::Offset<flatbuffers::Vector<float>> oc2w, og2w;
    if (f.observed_cam_to_world) {
      oc2w = fb.CreateVector(f.observed_cam_to_world->data(), 16);
      og2w = fb.CreateVector(f.observed_grid_to_world->data(), 16);
    }
    frames.push_back(fbs::CreateFrame(fb, f.index, labels, in_view, c2w, g2w, intr, observed, oc2w,
                                      og2w, f.time_s));
  }
  const auto dims = fb.CreateVector(seq.grid.dims.data(), 3);
  const auto grid = fbs::CreateGridSpec(fb, dims, seq.grid.voxel_size);
  const auto frames_vec = fb.CreateVector(frames);
  const auto classes_vec = fb.CreateVector(classes);
  const auto source = fb.CreateString(seq.source);
  const auto split = fb.CreateString(seq.split);
  const auto scene_id = fb.CreateString(seq.scene_id);
  const std::uint16_t minor =
      observation ? kSequenceVersionMinor : kSequenceVersionMinorNoObservation;
  const auto root = fbs::CreateSequence(fb, kSequenceVersionMajor, minor, scene_id, split, source,
                                        grid, classes_vec, frames_vec);
  fbs::FinishSequenceBuffer(fb, root);
  std::vector<std::uint8_t> out(fb.GetBufferPointer(), fb.GetBufferPointer() + fb.GetSize());
  detail::append_sequence_trailer(out);
  return out;
}

Sequence decode_sequence(std::span<const std::uint8_t> file, const std::string& name) {
  // The checksum first: a damaged file is refused as damaged, whatever else it looks like.
  const detail::SequenceBody body = detail::split_sequence_trailer(file, name);
  const std::span<const std::uint8_t> bytes = body.bytes;
  if (bytes.size() < 8) {
    fail(name,
         "truncated: " + std::to_string(bytes.size()) + " bytes is too short for a sequence file");
  }
  if (!fbs::SequenceBufferHasIdentifier(bytes.data())) {
    fail(name, "not an occwm sequence file (file identifier is not \"OCSQ\")");
  }
  flatbuffers::Verifier verifier(bytes.data(), bytes.size());
  if (!fbs::VerifySequenceBuffer(verifier)) {
    fail(name, "corrupt or truncated sequence file (FlatBuffers verification failed)");
  }
  const fbs::Sequence* root = fbs::GetSequence(bytes.data());
  if (root->version_major() == 0) fail(name, "missing format version");
  if (root->version_major() > kSequenceVersionMajor) {
    fail(name, "sequence format version " + std::to_string(root->version_major()) + "." +
                   std::to_string(root->version_minor()) + " is newer than this reader (" +
                   std::to_string(kSequenceVersionMajor) + "." +
                   std::to_string(kSequenceVersionMinor) + "); upgrade occwm");
  }
  if (!body.has_trailer) {
    if (root->version_major() > 1 || root->version_minor() >= 1) {
      fail(name, "no checksum trailer, but format " + std::to_string(root->version_major()) + "." +
                     std::to_string(root->version_minor()) +
                     " files end with one: the file is truncated or damaged");
    }
    // Format 1.0 (before the trailer): still read, so that existing data sets keep working,
    // but damage to it cannot be detected.
    engine::logger().warn(
        "{}: sequence format 1.0 carries no checksum, so damage to it cannot be detected; "
        "rewrite it to add one (any occwm writer does: docs/sequence-format.md)",
        name);
  }
  Sequence seq;
  if (root->scene_id() != nullptr) seq.scene_id = root->scene_id()->str();
  if (root->split() != nullptr) seq.split = root->split()->str();
  if (root->source() != nullptr) seq.source = root->source()->str();
  const fbs::GridSpec* grid = root->grid();
  if (grid == nullptr || grid->dims() == nullptr) fail(name, "missing grid spec");
  if (grid->dims()->size() != 3) fail(name, "grid spec must have 3 dimensions");
  for (flatbuffers::uoffset_t i = 0; i < 3; ++i) seq.grid.dims[i] = grid->dims()->Get(i);
  seq.grid.voxel_size = grid->voxel_size();
  check_grid(seq.grid, name);
  if (root->classes() != nullptr) {
    for (const auto* c : *root->classes()) {
      if (c->name() == nullptr || c->rgb() == nullptr || c->rgb()->size() != 3) {
        fail(name, "class table entry " + std::to_string(c->id()) + " lacks a name or colour");
      }
      seq.classes.push_back(
          {c->id(), c->name()->str(), {c->rgb()->Get(0), c->rgb()->Get(1), c->rgb()->Get(2)}});
    }
  }
  if (root->frames() == nullptr) fail(name, "no frames table");
  if (root->frames()->size() > kMaxFrames) fail(name, "too many frames");
  const std::size_t n = seq.grid.voxel_count();
  seq.frames.reserve(root->frames()->size());
  for (flatbuffers::uoffset_t i = 0; i < root->frames()->size(); ++i) {
    const fbs::Frame* in = root->frames()->Get(i);
    const std::string ctx = frame_ctx(name, i);
    Frame f;
    f.index = in->index();
    if (in->labels() == nullptr) throw FormatError(ctx + ": missing labels");
    f.labels = read_blob(in->labels(), n, ctx + " labels");
    if (in->in_view() != nullptr) {
      f.in_view =
          detail::unpack_bits(read_blob(in->in_view(), (n + 7) / 8, ctx + " in-view mask"), n);
    }
    f.cam_to_world = read_mat4(in->cam_to_world(), ctx, "cam_to_world");
    f.grid_to_world = read_mat4(in->grid_to_world(), ctx, "grid_to_world");
    if (in->observed() != nullptr)
      f.observed = read_blob(in->observed(), n, ctx + " observed labels");
    if (in->observed_cam_to_world() != nullptr || in->observed_grid_to_world() != nullptr) {
      f.observed_cam_to_world =
          read_mat4(in->observed_cam_to_world(), ctx, "observed_cam_to_world");
      f.observed_grid_to_world =
          read_mat4(in->observed_grid_to_world(), ctx, "observed_grid_to_world");
    }
    f.time_s = in->time();
    if (in->intrinsics() == nullptr) throw FormatError(ctx + ": missing intrinsics");
    const auto* k = in->intrinsics();
    f.intrinsics = {k->fx(), k->fy(), k->cx(), k->cy(), k->width(), k->height()};
    seq.frames.push_back(std::move(f));
  }
  validate_sequence(seq, name);
  return seq;
}

Sequence read_sequence(const fs::path& path) {
  const auto bytes = read_file_bytes(path);
  return decode_sequence(bytes, path.string());
}

void write_sequence(const fs::path& path, const Sequence& seq, const WriteOptions& opts) {
  const auto bytes = encode_sequence(seq, opts);
  write_file_atomic(path, bytes);
}

std::vector<fs::path> list_sequence_files(const fs::path& dir) {
  std::error_code ec;
  if (fs::is_regular_file(dir, ec)) return {dir};
  if (!fs::is_directory(dir, ec)) throw IoError(dir.string() + ": no such file or directory");
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.is_regular_file() && e.path().extension() == kSequenceExtension) out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace occwm
