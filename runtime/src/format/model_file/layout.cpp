// The byte-level checks of a model file: identifier, version, FlatBuffers verification, the
// weight region, buffers and the tensor table. Everything here runs before any block is read.
#include <algorithm>
#include <cstring>
#include <string>
#include <unordered_set>

#include "format/model_file/internal.h"
#include "occwm/error.h"
#include "occwm/model_file.h"

namespace occwm::detail {
namespace {

[[noreturn]] void fail(const std::string& name, const std::string& what) {
  throw FormatError(name + ": " + what);
}

std::string version_str(unsigned major, unsigned minor) {
  return std::to_string(major) + "." + std::to_string(minor);
}

std::size_t dtype_size(fbm::DType t) {
  switch (t) {
    case fbm::DType::F32:
      return 4;
    case fbm::DType::F16:
    case fbm::DType::BF16:
      return 2;
    case fbm::DType::I8:
      return 1;
  }
  return 0;
}

// Reads the two version fields of the root table with bounds checks only, so that a file of a
// newer major version is refused by its version even if its newer layout fails verification.
bool peek_version(const std::uint8_t* b, std::size_t n, unsigned& major, unsigned& minor) {
  flatbuffers::Verifier v(b, n);
  const auto root = flatbuffers::ReadScalar<flatbuffers::uoffset_t>(b);
  if (root % 4 != 0 || root > n - 4) return false;
  const auto* t = reinterpret_cast<const flatbuffers::Table*>(b + root);
  if (!t->VerifyTableStart(v) ||
      !t->VerifyField<std::uint16_t>(v, fbm::Model::VT_VERSION_MAJOR, 2) ||
      !t->VerifyField<std::uint16_t>(v, fbm::Model::VT_VERSION_MINOR, 2)) {
    return false;
  }
  major = t->GetField<std::uint16_t>(fbm::Model::VT_VERSION_MAJOR, 0);
  minor = t->GetField<std::uint16_t>(fbm::Model::VT_VERSION_MINOR, 0);
  return true;
}

bool verify_flatbuffer(const std::uint8_t* b, std::size_t n) {
  flatbuffers::Verifier::Options opts;
  opts.max_depth = 32;
  opts.max_tables = 1u << 20;
  opts.check_alignment = true;
  flatbuffers::Verifier v(b, n, opts);
  return fbm::VerifyModelBuffer(v);
}

void check_region(const std::string& name, const fbm::Model& m, std::size_t n, Layout& out) {
  const std::uint64_t w = m.weights_offset();
  const std::uint64_t s = m.weights_size();
  if (w == 0) fail(name, "weights_offset is missing");
  if (w % kModelAlignment != 0) {
    fail(name, "weight region at offset " + std::to_string(w) + " is not 64-byte aligned");
  }
  if (s % kModelAlignment != 0) {
    fail(name, "weight region size " + std::to_string(s) + " is not a multiple of 64");
  }
  const std::uint64_t body = n - kModelTrailerSize;
  if (w > body || s > body - w) {
    fail(name, "weight region [" + std::to_string(w) + ", +" + std::to_string(s) +
                   ") lies outside the file's " + std::to_string(body) +
                   " bytes before the trailer");
  }
  if (w + s != body) {
    fail(name, "file has " + std::to_string(body - w - s) +
                   " unexpected bytes between the weight region and the trailer");
  }
  out.weights_offset = w;
  out.weights_size = s;
}

// The FlatBuffers Verifier (2.0.8) checks that a vector's 4-byte length is aligned, not that
// 8-byte elements are: the two vectors of 8-byte elements (shapes, buffers) are checked here
// before any element is read.
void check_aligned8(const std::string& name, const std::string& what, const void* p,
                    const std::uint8_t* base) {
  const auto at = reinterpret_cast<std::uintptr_t>(p);
  if (at % 8 != 0) {
    fail(name, what + " at offset " + std::to_string(at - reinterpret_cast<std::uintptr_t>(base)) +
                   " is not 8-byte aligned");
  }
}

std::vector<std::uint64_t> read_shape(const std::string& where, const fbm::Tensor& t,
                                      const std::string& name, const std::uint8_t* base) {
  const auto* shape = t.shape();
  if (shape == nullptr || shape->size() == 0) fail(name, where + ": shape is missing");
  check_aligned8(name, where + ": shape", shape->Data(), base);
  if (shape->size() > static_cast<flatbuffers::uoffset_t>(kMaxRank)) {
    fail(name, where + ": " + std::to_string(shape->size()) + " dimensions (at most " +
                   std::to_string(kMaxRank) + ")");
  }
  std::vector<std::uint64_t> dims;
  for (flatbuffers::uoffset_t i = 0; i < shape->size(); ++i) {
    const std::int64_t d = shape->Get(i);
    if (d < 1 || d > kMaxDim) {
      fail(name, where + ": dimension " + std::to_string(i) + " = " + std::to_string(d) +
                     " is outside 1.." + std::to_string(kMaxDim));
    }
    dims.push_back(static_cast<std::uint64_t>(d));
  }
  return dims;
}

void check_tensors(const std::string& name, const fbm::Model& m, const std::uint8_t* base,
                   Layout& out) {
  const auto* tv = m.tensors();
  const auto* bv = m.buffers();
  if (tv == nullptr || tv->size() == 0) fail(name, "tensor table is missing");
  if (bv == nullptr) fail(name, "buffer table is missing");
  check_aligned8(name, "buffer table", bv->Data(), base);
  if (tv->size() > kMaxTensors) fail(name, "too many tensors (" + std::to_string(tv->size()) + ")");
  if (bv->size() != tv->size()) {
    fail(name, std::to_string(bv->size()) + " buffers for " + std::to_string(tv->size()) +
                   " tensors (each tensor has its own buffer)");
  }
  std::uint64_t prev_end = 0;
  for (flatbuffers::uoffset_t i = 0; i < bv->size(); ++i) {
    const fbm::Buffer* b = bv->Get(i);
    const std::string where = "buffer " + std::to_string(i);
    if (b->offset() % kModelAlignment != 0) {
      fail(name, where + ": offset " + std::to_string(b->offset()) + " is not 64-byte aligned");
    }
    if (b->offset() > out.weights_size || b->size() > out.weights_size - b->offset()) {
      fail(name, where + ": [" + std::to_string(b->offset()) + ", +" + std::to_string(b->size()) +
                     ") lies outside the weight region of " + std::to_string(out.weights_size) +
                     " bytes");
    }
    if (b->offset() < prev_end) {
      fail(name, where + ": starts at " + std::to_string(b->offset()) +
                     ", inside the previous buffer (which ends at " + std::to_string(prev_end) +
                     "); buffers are stored in ascending order without overlap");
    }
    prev_end = b->offset() + b->size();
  }

  std::unordered_set<std::string> names;
  std::vector<bool> buffer_used(bv->size(), false);
  for (flatbuffers::uoffset_t i = 0; i < tv->size(); ++i) {
    const fbm::Tensor* t = tv->Get(i);
    TensorSlot slot;
    slot.name = t->name()->str();
    const std::string where = "tensor " + std::to_string(i) + " ('" + printable(slot.name) + "')";
    if (slot.name.empty()) fail(name, where + ": name is empty");
    if (!names.insert(slot.name).second) fail(name, where + ": name is not unique");
    const auto dt = static_cast<unsigned>(t->dtype());
    if (dt > static_cast<unsigned>(fbm::DType::MAX)) {
      fail(name, where + ": unknown dtype " + std::to_string(dt));
    }
    slot.dtype = t->dtype();
    const auto dims = read_shape(where, *t, name, base);
    std::uint64_t bytes = dtype_size(slot.dtype);
    for (std::uint64_t d : dims) {
      if (__builtin_mul_overflow(bytes, d, &bytes) || bytes > out.weights_size) {
        fail(name, where + ": shape " + shape_str({dims.begin(), dims.end()}) +
                       " needs more bytes than the weight region holds");
      }
      slot.shape.push_back(static_cast<std::int64_t>(d));
    }
    if (t->buffer() >= bv->size()) {
      fail(name, where + ": buffer index " + std::to_string(t->buffer()) + " is out of range (" +
                     std::to_string(bv->size()) + " buffers)");
    }
    if (buffer_used[t->buffer()]) {
      fail(name,
           where + ": buffer " + std::to_string(t->buffer()) + " is shared with another tensor");
    }
    buffer_used[t->buffer()] = true;
    const fbm::Buffer* b = bv->Get(t->buffer());
    if (b->size() != bytes) {
      fail(name, where + ": shape " + shape_str(slot.shape) + " x " + dtype_name(slot.dtype) +
                     " is " + std::to_string(bytes) + " bytes, its buffer holds " +
                     std::to_string(b->size()));
    }
    slot.offset = out.weights_offset + b->offset();
    slot.size = bytes;
    slot.data = base + slot.offset;
    if (reinterpret_cast<std::uintptr_t>(slot.data) % kModelAlignment != 0) {
      fail(name, where + ": data at offset " + std::to_string(slot.offset) + " is not aligned");
    }
    const bool quantised = slot.dtype == fbm::DType::I8;
    if (quantised) {
      if (t->quant_axis() < 0 || static_cast<std::size_t>(t->quant_axis()) >= dims.size()) {
        fail(name, where + ": quant_axis " + std::to_string(t->quant_axis()) + " is out of range");
      }
      if (t->quant_scales() < 0 || static_cast<std::uint32_t>(t->quant_scales()) >= tv->size()) {
        fail(name, where + ": quant_scales " + std::to_string(t->quant_scales()) +
                       " is not a tensor index");
      }
      slot.quant_scales = t->quant_scales();
    } else if (t->quant_axis() != -1 || t->quant_scales() != -1) {
      fail(name,
           where + ": quantisation fields are set on a " + dtype_name(slot.dtype) + " tensor");
    }
    out.tensors.push_back(std::move(slot));
    if (t->sources() != nullptr) {
      std::vector<std::string> src;
      for (const auto* s : *t->sources()) src.push_back(s->str());
      out.sources.push_back(std::move(src));
    } else {
      out.sources.emplace_back();
    }
  }
  // Per-channel scales of quantised tensors: float32, one per channel along the axis.
  for (std::size_t i = 0; i < out.tensors.size(); ++i) {
    const TensorSlot& t = out.tensors[i];
    if (t.quant_scales < 0) continue;
    const TensorSlot& s = out.tensors[static_cast<std::size_t>(t.quant_scales)];
    const auto axis =
        static_cast<std::size_t>(tv->Get(static_cast<flatbuffers::uoffset_t>(i))->quant_axis());
    if (s.dtype != fbm::DType::F32 || s.shape != std::vector<std::int64_t>{t.shape[axis]}) {
      fail(name, "tensor " + std::to_string(i) + " ('" + printable(t.name) +
                     "'): its scales tensor '" + printable(s.name) + "' is not f32 of shape [" +
                     std::to_string(t.shape[axis]) + "]");
    }
  }
}

}  // namespace

const fbm::Model& check_layout(std::span<const std::uint8_t> bytes, const std::string& name,
                               Layout& out) {
  const std::uint8_t* b = bytes.data();
  const std::size_t n = bytes.size();
  if (reinterpret_cast<std::uintptr_t>(b) % kModelAlignment != 0) {
    fail(name, "model buffer is not 64-byte aligned in memory");
  }
  if (n < 8 + kModelTrailerSize) {
    fail(name, "truncated: " + std::to_string(n) + " bytes is too short for a model file");
  }
  if (!fbm::ModelBufferHasIdentifier(b)) {
    fail(name, "not an occwm model file (file identifier is not \"OCWM\")");
  }
  const std::size_t fb_limit =
      std::min<std::size_t>(n - kModelTrailerSize, FLATBUFFERS_MAX_BUFFER_SIZE - 1);
  unsigned major = 0, minor = 0;
  if (peek_version(b, fb_limit, major, minor)) {
    if (major > kModelFormatMajor) {
      fail(name, "model format version " + version_str(major, minor) +
                     " is newer than this reader (" +
                     version_str(kModelFormatMajor, kModelFormatMinor) + "); upgrade occwm");
    }
    if (major == 0) fail(name, "missing model format version");
  }
  if (!model_trailer_magic_ok(b + n - kModelTrailerSize)) {
    fail(name, "truncated or damaged: the last 16 bytes are not the model file trailer");
  }
  if (!verify_flatbuffer(b, fb_limit)) {
    fail(name, "corrupt model file: the FlatBuffer (first " + std::to_string(fb_limit) +
                   " bytes) fails verification");
  }
  const fbm::Model& m = *fbm::GetModel(b);
  if (m.version_major() == 0) fail(name, "missing model format version");
  check_region(name, m, n, out);
  // Verify again over the bytes before the weight region only: no table, vector or string of
  // the FlatBuffer may reach into the weights.
  if (!verify_flatbuffer(b, std::min<std::size_t>(static_cast<std::size_t>(out.weights_offset),
                                                  FLATBUFFERS_MAX_BUFFER_SIZE - 1))) {
    fail(name,
         "corrupt model file: the FlatBuffer reaches past the start of the weight region "
         "at offset " +
             std::to_string(out.weights_offset));
  }
  out.version_major = m.version_major();
  out.version_minor = m.version_minor();
  check_tensors(name, m, b, out);
  return m;
}

}  // namespace occwm::detail
