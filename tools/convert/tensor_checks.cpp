// The export's tensors checked against model.json's table (sha256 of each tensor's bytes, as the
// exporter computes it) and for finite values. OpenSSL's libcrypto computes the digests.
#include "occwm/convert/tensor_checks.h"

#include <openssl/evp.h>

#include <cmath>
#include <cstring>

namespace occwm::convert {

std::string sha256_hex(std::span<const std::uint8_t> bytes) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  if (EVP_Digest(bytes.data(), bytes.size(), md, &n, EVP_sha256(), nullptr) != 1) return {};
  static const char* hex = "0123456789abcdef";
  std::string out(static_cast<std::size_t>(n) * 2, '0');
  for (unsigned int i = 0; i < n; ++i) {
    out[2 * i] = hex[md[i] >> 4];
    out[2 * i + 1] = hex[md[i] & 15];
  }
  return out;
}

long first_non_finite_f32(std::span<const std::uint8_t> bytes) {
  const std::size_t n = bytes.size() / sizeof(float);
  for (std::size_t i = 0; i < n; ++i) {
    float v;
    std::memcpy(&v, bytes.data() + i * sizeof(float), sizeof v);
    if (!std::isfinite(v)) return static_cast<long>(i);
  }
  return -1;
}

}  // namespace occwm::convert
