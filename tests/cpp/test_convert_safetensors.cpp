// The converter's safetensors reader on hand-made files: every check of docs/export-format.md
// ("A reader must check: ...") refuses with a message naming the file and the tensor.
#include <gtest/gtest.h>

#include <cstring>
#include <string>

#include "occwm/convert/safetensors.h"
#include "occwm/error.h"

namespace occwm {
namespace {

using Bytes = std::vector<std::uint8_t>;

Bytes file(const std::string& header, std::size_t data_bytes, bool pad = true) {
  std::string h = header;
  if (pad) h.append((8 - h.size() % 8) % 8, ' ');
  const std::uint64_t n = h.size();
  std::string s(8, '\0');
  std::memcpy(s.data(), &n, 8);
  s += h;
  s.append(data_bytes, '\0');
  return Bytes(s.begin(), s.end());
}

void expect_refused(const Bytes& b, const std::string& needle) {
  try {
    (void)convert::parse_safetensors(b, "x.safetensors");
    ADD_FAILURE() << "accepted; expected \"" << needle << "\"";
  } catch (const FormatError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(needle), std::string::npos) << msg;
    EXPECT_EQ(msg.rfind("x.safetensors: ", 0), 0u) << msg;
  }
}

TEST(Safetensors, ReadsAValidFile) {
  const auto f = convert::parse_safetensors(
      file(R"({"b":{"dtype":"F32","shape":[2,3],"data_offsets":[8,32]},)"
           R"("a":{"dtype":"I64","shape":[1],"data_offsets":[0,8]},"__metadata__":{"k":"v"}})",
           32),
      "x");
  ASSERT_EQ(f.tensors.size(), 2u);
  EXPECT_EQ(f.tensors.at("b").shape, (std::vector<std::int64_t>{2, 3}));
  EXPECT_EQ(f.tensors.at("b").size, 24u);
  EXPECT_EQ(f.data(f.tensors.at("a")).size(), 8u);
  EXPECT_EQ(f.metadata.at("k"), "v");
  // An unpadded header is still a valid file.
  EXPECT_NO_THROW(convert::parse_safetensors(
      file(R"({"a":{"dtype":"U8","shape":[3],"data_offsets":[0,3]}})", 3, false), "x"));
}

TEST(Safetensors, RefusesBadHeaders) {
  expect_refused(Bytes{1, 2, 3}, "truncated");
  Bytes big = file("{}", 0);
  const std::uint64_t n = 1ull << 40;
  std::memcpy(big.data(), &n, 8);
  expect_refused(big, "header length 1099511627776 exceeds the file");
  expect_refused(file("{not json", 0), "header is not valid JSON");
  expect_refused(file("[1, 2]", 0), "header is not a JSON object");
  expect_refused(file("\"\xff\xfe\"", 0), "header is not valid JSON");
  expect_refused(file(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]},)"
                      R"("a":{"dtype":"F32","shape":[1],"data_offsets":[4,8]}})",
                      8),
                 "names tensor 'a' more than once");
  expect_refused(file(R"({"__metadata__":{"k":1}})", 0), "__metadata__ value 'k' is not a string");
}

TEST(Safetensors, RefusesBadEntries) {
  expect_refused(file(R"({"a":{"dtype":"F128","shape":[1],"data_offsets":[0,16]}})", 16),
                 "tensor 'a': dtype is missing or unknown");
  expect_refused(file(R"({"a":{"dtype":"F32","shape":[-1],"data_offsets":[0,4]}})", 4),
                 "tensor 'a': shape [-1] is not a list of non-negative integers");
  expect_refused(file(R"({"a":{"dtype":"F32","shape":[1.5],"data_offsets":[0,4]}})", 4),
                 "is not a list of non-negative integers");
  expect_refused(file(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,4]}})", 4),
                 "tensor 'a': data_offsets [0,4] span 4 bytes, its shape [2] x F32 needs 8");
  expect_refused(file(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[4,0]}})", 4),
                 "data_offsets are not [begin, end]");
  expect_refused(file(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})", 2),
                 "reach past the data");
  expect_refused(file(R"({"a":{"dtype":"F32","shape":[4294967296,4294967296,4294967296],)"
                      R"("data_offsets":[0,4]}})",
                      4),
                 "overflows");
}

TEST(Safetensors, RefusesGapsOverlapsAndUncoveredData) {
  expect_refused(file(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]},)"
                      R"("b":{"dtype":"F32","shape":[1],"data_offsets":[8,12]}})",
                      12),
                 "tensor 'b' starts at data offset 8, expected 4 (gap)");
  expect_refused(file(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},)"
                      R"("b":{"dtype":"F32","shape":[1],"data_offsets":[4,8]}})",
                      8),
                 "(overlap)");
  expect_refused(file(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})", 12),
                 "the data is 12 bytes, the tensors cover 4");
}

}  // namespace
}  // namespace occwm
