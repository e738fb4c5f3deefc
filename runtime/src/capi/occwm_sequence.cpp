// The C API of the sequence reader (occwm/occwm_sequence.h): no exception crosses it.
#include <cstdio>
#include <exception>
#include <new>

#include "occwm/error.h"
#include "occwm/occwm_sequence.h"
#include "occwm/sequence.h"

struct occwm_sequence {
  occwm::Sequence seq;
};

namespace {
void write_error(char* error, size_t size, const char* msg) {
  if (error != nullptr && size > 0) std::snprintf(error, size, "%s", msg);
}
}  // namespace

extern "C" {

occwm_status occwm_sequence_open(const char* path, occwm_sequence** out, char* error,
                                 size_t error_size) {
  if (out == nullptr) {
    write_error(error, error_size, "occwm_sequence_open: out is NULL");
    return OCCWM_INVALID_ARGUMENT;
  }
  *out = nullptr;
  if (path == nullptr) {
    write_error(error, error_size, "occwm_sequence_open: path is NULL");
    return OCCWM_INVALID_ARGUMENT;
  }
  try {
    auto* s = new occwm_sequence{occwm::read_sequence(path)};
    *out = s;
    write_error(error, error_size, "");
    return OCCWM_OK;
  } catch (const occwm::FormatError& e) {
    write_error(error, error_size, e.what());
    return OCCWM_FORMAT_ERROR;
  } catch (const occwm::IoError& e) {
    write_error(error, error_size, e.what());
    return OCCWM_IO_ERROR;
  } catch (const std::bad_alloc&) {
    write_error(error, error_size, "occwm_sequence_open: out of memory");
    return OCCWM_OUT_OF_MEMORY;
  } catch (const std::exception& e) {
    write_error(error, error_size, e.what());
    return OCCWM_INTERNAL;
  } catch (...) {
    write_error(error, error_size, "occwm_sequence_open: unknown error");
    return OCCWM_INTERNAL;
  }
}

void occwm_sequence_free(occwm_sequence* seq) { delete seq; }

int32_t occwm_sequence_frame_count(const occwm_sequence* seq) {
  return seq == nullptr ? 0 : static_cast<int32_t>(seq->seq.frames.size());
}

size_t occwm_sequence_voxel_count(const occwm_sequence* seq) {
  return seq == nullptr ? 0 : seq->seq.grid.voxel_count();
}

occwm_status occwm_sequence_frame(const occwm_sequence* seq, int32_t index, const uint8_t** labels,
                                  occwm_pose* pose) {
  if (seq == nullptr || labels == nullptr || pose == nullptr) return OCCWM_INVALID_ARGUMENT;
  if (index < 0 || static_cast<size_t>(index) >= seq->seq.frames.size()) return OCCWM_OUT_OF_RANGE;
  const occwm::Frame& f = seq->seq.frames[static_cast<size_t>(index)];
  *labels = f.labels.data();
  for (size_t i = 0; i < 16; ++i) {
    pose->cam_to_world[i] = static_cast<double>(f.cam_to_world[i]);
    pose->grid_to_world[i] = static_cast<double>(f.grid_to_world[i]);
  }
  return OCCWM_OK;
}

}  // extern "C"
