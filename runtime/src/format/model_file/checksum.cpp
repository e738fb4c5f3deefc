// The model file checksum (docs/model-format.md "Checksum") and the trailer that stores it.
//
// Four independent 64-bit lanes take the little-endian 8-byte words in turn (word i goes to
// lane i mod 4): lane = rotl(lane + word * K1, 31) * K2. Each step is a bijection of the lane
// for a fixed word, so changing any single word always changes the result. The tail (< 8
// bytes) is zero-extended into one more word; the lanes and the byte length are then folded
// with the splitmix64 finaliser. About 8 bytes per cycle: checking 70 MB takes ~10 ms.
#include <bit>
#include <cstdio>
#include <cstring>

#include "occwm/error.h"
#include "occwm/model_file.h"

namespace occwm {
namespace {

constexpr std::uint64_t kK1 = 0x9e3779b97f4a7c15ULL;
constexpr std::uint64_t kK2 = 0xbf58476d1ce4e5b9ULL;
constexpr std::uint64_t kK3 = 0x94d049bb133111ebULL;
constexpr char kTrailerMagic[8] = {'O', 'C', 'W', 'M', 'S', 'U', 'M', '1'};

static_assert(std::endian::native == std::endian::little, "the model file is little-endian");

std::uint64_t lane_step(std::uint64_t lane, std::uint64_t word) {
  return std::rotl(lane + word * kK1, 31) * kK2;
}

std::uint64_t mix(std::uint64_t z) {
  z = (z ^ (z >> 30)) * kK2;
  z = (z ^ (z >> 27)) * kK3;
  return z ^ (z >> 31);
}

}  // namespace

std::uint64_t model_checksum(std::span<const std::uint8_t> bytes) {
  std::uint64_t lane[4] = {0x6f6363776d000001ULL, 0x6f6363776d000002ULL, 0x6f6363776d000003ULL,
                           0x6f6363776d000004ULL};
  const std::size_t words = bytes.size() / 8;
  const std::uint8_t* p = bytes.data();
  std::size_t i = 0;
  for (; i + 4 <= words; i += 4) {
    std::uint64_t w[4];
    std::memcpy(w, p + i * 8, sizeof w);
    lane[0] = lane_step(lane[0], w[0]);
    lane[1] = lane_step(lane[1], w[1]);
    lane[2] = lane_step(lane[2], w[2]);
    lane[3] = lane_step(lane[3], w[3]);
  }
  for (; i < words; ++i) {
    std::uint64_t w;
    std::memcpy(&w, p + i * 8, sizeof w);
    lane[i % 4] = lane_step(lane[i % 4], w);
  }
  if (const std::size_t tail = bytes.size() % 8; tail != 0) {
    std::uint64_t w = 0;
    std::memcpy(&w, p + words * 8, tail);
    lane[words % 4] = lane_step(lane[words % 4], w);
  }
  std::uint64_t h = mix(bytes.size());
  for (std::uint64_t l : lane) h = mix(h ^ l) + kK1;
  return h;
}

std::uint64_t verify_checksum(const std::string& name, std::span<const std::uint8_t> body,
                              std::uint64_t stored) {
  const std::uint64_t actual = model_checksum(body);
  if (stored != actual) {
    char msg[160];
    std::snprintf(msg, sizeof msg,
                  "checksum mismatch: the trailer stores %016llx, the bytes give %016llx "
                  "(the file is damaged)",
                  static_cast<unsigned long long>(stored), static_cast<unsigned long long>(actual));
    throw FormatError(name + ": " + msg);
  }
  return actual;
}

void append_model_trailer(std::vector<std::uint8_t>& bytes) {
  const std::uint64_t sum = model_checksum(bytes);
  const std::size_t at = bytes.size();
  bytes.resize(at + kModelTrailerSize);
  std::memcpy(bytes.data() + at, kTrailerMagic, 8);
  std::memcpy(bytes.data() + at + 8, &sum, 8);
}

namespace detail {

bool model_trailer_magic_ok(const std::uint8_t* trailer) {
  return std::memcmp(trailer, kTrailerMagic, 8) == 0;
}

}  // namespace detail
}  // namespace occwm
