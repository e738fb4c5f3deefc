#include "format/sequence/trailer.h"

#include <zlib.h>

#include <algorithm>
#include <cinttypes>
#include <cstdio>
#include <cstring>

#include "occwm/error.h"

namespace occwm::detail {
namespace {

constexpr char kMagic[8] = {'O', 'C', 'S', 'Q', 'C', 'R', 'C', '1'};

std::uint32_t crc32_of(std::span<const std::uint8_t> bytes) {
  // zlib takes uInt lengths: feed large inputs in pieces.
  uLong crc = ::crc32(0L, Z_NULL, 0);
  std::size_t done = 0;
  while (done < bytes.size()) {
    const std::size_t n = std::min<std::size_t>(bytes.size() - done, std::size_t{1} << 30);
    crc = ::crc32(crc, bytes.data() + done, static_cast<uInt>(n));
    done += n;
  }
  return static_cast<std::uint32_t>(crc);
}

void put_u32(std::vector<std::uint8_t>& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}

std::uint32_t get_u32(const std::uint8_t* p) {
  return std::uint32_t{p[0]} | std::uint32_t{p[1]} << 8 | std::uint32_t{p[2]} << 16 |
         std::uint32_t{p[3]} << 24;
}

}  // namespace

void append_sequence_trailer(std::vector<std::uint8_t>& bytes) {
  if (bytes.size() > UINT32_MAX) throw FormatError("sequence file larger than 4 GiB");
  const std::uint32_t crc = crc32_of(bytes);
  const auto size = static_cast<std::uint32_t>(bytes.size());
  bytes.insert(bytes.end(), kMagic, kMagic + sizeof kMagic);
  put_u32(bytes, crc);
  put_u32(bytes, size);
}

SequenceBody split_sequence_trailer(std::span<const std::uint8_t> file, const std::string& name) {
  if (file.size() < kSequenceTrailerSize) return {file, false};
  const std::uint8_t* t = file.data() + file.size() - kSequenceTrailerSize;
  if (std::memcmp(t, kMagic, sizeof kMagic) != 0) return {file, false};
  const auto body = file.first(file.size() - kSequenceTrailerSize);
  const std::uint32_t want_crc = get_u32(t + 8);
  const std::uint32_t want_size = get_u32(t + 12);
  if (want_size != body.size()) {
    throw FormatError(name + ": the checksum trailer covers " + std::to_string(want_size) +
                      " bytes but " + std::to_string(body.size()) +
                      " precede it (the file is damaged)");
  }
  const std::uint32_t crc = crc32_of(body);
  if (crc != want_crc) {
    char msg[160];
    std::snprintf(msg, sizeof msg,
                  ": checksum mismatch: the trailer stores CRC-32 %08" PRIx32
                  ", the bytes give %08" PRIx32 " (the file is damaged)",
                  want_crc, crc);
    throw FormatError(name + msg);
  }
  return {body, true};
}

}  // namespace occwm::detail
