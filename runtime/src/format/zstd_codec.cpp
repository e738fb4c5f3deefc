#include "format/zstd_codec.h"

#include <zstd.h>

#include "occwm/error.h"

namespace occwm::detail {

std::vector<std::uint8_t> zstd_compress(std::span<const std::uint8_t> raw, int level) {
  std::vector<std::uint8_t> out(ZSTD_compressBound(raw.size()));
  const std::size_t n = ZSTD_compress(out.data(), out.size(), raw.data(), raw.size(), level);
  if (ZSTD_isError(n)) {
    throw FormatError(std::string("zstd compression failed: ") + ZSTD_getErrorName(n));
  }
  out.resize(n);
  return out;
}

std::vector<std::uint8_t> zstd_decompress(std::span<const std::uint8_t> data, std::size_t raw_size,
                                          const std::string& what) {
  const unsigned long long declared = ZSTD_getFrameContentSize(data.data(), data.size());
  if (declared == ZSTD_CONTENTSIZE_ERROR) {
    throw FormatError(what + ": not a zstd frame");
  }
  if (declared != ZSTD_CONTENTSIZE_UNKNOWN && declared != raw_size) {
    throw FormatError(what + ": zstd frame declares " + std::to_string(declared) +
                      " bytes, expected " + std::to_string(raw_size));
  }
  std::vector<std::uint8_t> out(raw_size);
  const std::size_t n = ZSTD_decompress(out.data(), out.size(), data.data(), data.size());
  if (ZSTD_isError(n)) {
    throw FormatError(what + ": corrupt zstd data (" + ZSTD_getErrorName(n) + ")");
  }
  if (n != raw_size) {
    throw FormatError(what + ": decoded " + std::to_string(n) + " bytes, expected " +
                      std::to_string(raw_size));
  }
  return out;
}

std::vector<std::uint8_t> pack_bits(std::span<const std::uint8_t> values) {
  std::vector<std::uint8_t> bits((values.size() + 7) / 8, 0);
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (values[i] != 0) bits[i / 8] = static_cast<std::uint8_t>(bits[i / 8] | (1u << (i % 8)));
  }
  return bits;
}

std::vector<std::uint8_t> unpack_bits(std::span<const std::uint8_t> bits, std::size_t count) {
  std::vector<std::uint8_t> values(count);
  for (std::size_t i = 0; i < count; ++i) values[i] = (bits[i / 8] >> (i % 8)) & 1u;
  return values;
}

}  // namespace occwm::detail
