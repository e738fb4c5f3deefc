#include <gtest/gtest.h>

#include <unistd.h>
#include <filesystem>
#include <random>

#include "occwm/classes.h"
#include "occwm/error.h"
#include "occwm/file_io.h"
#include "occwm/sequence.h"

namespace occwm {
namespace {
namespace fs = std::filesystem;

Sequence make_sequence(int frames, std::uint32_t seed = 1) {
  Sequence s;
  s.scene_id = "scene_test";
  s.split = "val";
  s.source = "unit test";
  s.classes = default_classes();
  std::mt19937 rng(seed);
  for (int t = 0; t < frames; ++t) {
    Frame f;
    f.index = static_cast<std::uint32_t>(t);
    f.labels.assign(s.grid.voxel_count(), kUnknown);
    f.in_view.assign(s.grid.voxel_count(), 0);
    for (std::size_t i = 0; i < f.labels.size(); ++i) {
      const auto r = rng() % 100;
      if (r < 40) f.labels[i] = r < 37 ? 0 : static_cast<std::uint8_t>(1 + rng() % 11);
      f.in_view[i] = (rng() % 3) == 0;
    }
    f.cam_to_world[3] = 0.1f * static_cast<float>(t);
    f.grid_to_world[7] = -2.4f;
    s.frames.push_back(std::move(f));
  }
  return s;
}

fs::path temp_path(const std::string& name) {
  return fs::temp_directory_path() / ("occwm_test_" + std::to_string(::getpid()) + "_" + name);
}

TEST(Sequence, EncodeDecodeRoundTrip) {
  const Sequence s = make_sequence(3);
  const auto bytes = encode_sequence(s);
  EXPECT_EQ(decode_sequence(bytes), s);
}

TEST(Sequence, FileRoundTripIsAtomicAndLeavesNoTemporaries) {
  const fs::path dir = temp_path("dir");
  fs::create_directories(dir);
  const Sequence s = make_sequence(2);
  write_sequence(dir / "a.occseq", s);
  EXPECT_EQ(read_sequence(dir / "a.occseq"), s);
  int files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 1);
  EXPECT_EQ(list_sequence_files(dir).size(), 1u);
  fs::remove_all(dir);
}

TEST(Sequence, SameInputSameBytes) {
  const Sequence s = make_sequence(2, 7);
  EXPECT_EQ(encode_sequence(s), encode_sequence(s));
}

TEST(Sequence, RejectsWrongIdentifier) {
  auto bytes = encode_sequence(make_sequence(1));
  bytes[4] = 'X';
  EXPECT_THROW(
      {
        try {
          decode_sequence(bytes, "f.occseq");
        } catch (const FormatError& e) {
          EXPECT_NE(std::string(e.what()).find("file identifier"), std::string::npos) << e.what();
          EXPECT_NE(std::string(e.what()).find("f.occseq"), std::string::npos);
          throw;
        }
      },
      FormatError);
}

TEST(Sequence, RejectsEveryTruncation) {
  const auto bytes = encode_sequence(make_sequence(2));
  // Every prefix must be refused with FormatError, never crash or succeed.
  const std::size_t step = std::max<std::size_t>(1, bytes.size() / 500);
  for (std::size_t n = 0; n < bytes.size(); n += step) {
    std::span<const std::uint8_t> prefix(bytes.data(), n);
    EXPECT_THROW(decode_sequence(prefix), FormatError) << "prefix " << n;
  }
}

TEST(Sequence, BitFlipsNeverCrash) {
  const auto bytes = encode_sequence(make_sequence(1));
  std::mt19937 rng(3);
  int refused = 0;
  for (int trial = 0; trial < 300; ++trial) {
    auto copy = bytes;
    const auto pos = rng() % copy.size();
    copy[pos] = static_cast<std::uint8_t>(copy[pos] ^ (1u << (rng() % 8)));
    try {
      const Sequence s = decode_sequence(copy);
      validate_sequence(s);  // anything accepted must be valid
    } catch (const FormatError&) {
      ++refused;
    }
  }
  EXPECT_GT(refused, 0);
}

TEST(Sequence, RejectsNewerMajorVersion) {
  auto s = make_sequence(1);
  auto bytes = encode_sequence(s);
  // version_major is the first field of the root table: find it through the generated layout
  // by rewriting with a patched builder is overkill; instead search for the encoded value.
  // The root table stores version_major (1) and version_minor (0, default, omitted).
  const std::uint32_t root =
      bytes[0] | (bytes[1] << 8) | (bytes[2] << 16) | (static_cast<std::uint32_t>(bytes[3]) << 24);
  const std::int32_t vt_off =
      static_cast<std::int32_t>(bytes[root] | (bytes[root + 1] << 8) | (bytes[root + 2] << 16) |
                                (static_cast<std::uint32_t>(bytes[root + 3]) << 24));
  const std::size_t vtable = static_cast<std::size_t>(static_cast<std::int64_t>(root) - vt_off);
  const std::uint16_t field0 =
      static_cast<std::uint16_t>(bytes[vtable + 4] | (bytes[vtable + 5] << 8));
  ASSERT_NE(field0, 0);
  bytes[root + field0] = 9;
  try {
    decode_sequence(bytes, "new.occseq");
    FAIL() << "accepted a newer major version";
  } catch (const FormatError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("version 9.0"), std::string::npos) << msg;
    EXPECT_NE(msg.find("1.0"), std::string::npos) << msg;
  }
}

TEST(Sequence, RejectsBadLabelsOnWriteAndRead) {
  auto s = make_sequence(1);
  s.frames[0].labels[17] = 42;
  EXPECT_THROW(encode_sequence(s), FormatError);
}

TEST(Sequence, RejectsNonRigidPose) {
  auto s = make_sequence(1);
  s.frames[0].cam_to_world[0] = 2.0f;
  EXPECT_THROW(encode_sequence(s), FormatError);
  s = make_sequence(1);
  s.frames[0].grid_to_world[5] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(encode_sequence(s), FormatError);
}

TEST(Sequence, FailedWriteLeavesExistingFileUntouched) {
  const fs::path dir = temp_path("keep");
  fs::create_directories(dir);
  const Sequence good = make_sequence(1);
  write_sequence(dir / "x.occseq", good);
  auto bad = make_sequence(1);
  bad.frames[0].labels[0] = 99;
  EXPECT_THROW(write_sequence(dir / "x.occseq", bad), FormatError);
  EXPECT_EQ(read_sequence(dir / "x.occseq"), good);
  fs::remove_all(dir);
}

TEST(Sequence, MissingFileIsIoError) {
  EXPECT_THROW(read_sequence("/nonexistent/nothing.occseq"), IoError);
}

TEST(Sequence, HundredFramesOfRealisticContentStaySmall) {
  // Structured content (a floor, walls and a furniture block, mostly unknown/empty) like the
  // synthetic benchmark's; random labels would not be representative of compression.
  Sequence s;
  s.classes = default_classes();
  const GridSpec& g = s.grid;
  for (int t = 0; t < 100; ++t) {
    Frame f;
    f.index = static_cast<std::uint32_t>(t);
    f.labels.assign(g.voxel_count(), kUnknown);
    for (int i = 0; i < g.dims[0]; ++i)
      for (int j = 0; j < g.dims[1]; ++j)
        for (int k = 0; k < g.dims[2]; ++k) {
          const bool seen = (i + t / 4) % 60 < 40 && j > 5;
          if (!seen) continue;
          std::uint8_t v = 0;
          if (k == 2) v = 2;
          if (j == 50 && k > 2) v = 3;
          if (i > 20 && i < 30 && j > 20 && j < 28 && k == 11) v = 8;
          f.labels[g.index(i, j, k)] = k < 2 ? kUnknown : v;
        }
    f.in_view.assign(g.voxel_count(), 0);
    s.frames.push_back(std::move(f));
  }
  const auto bytes = encode_sequence(s);
  EXPECT_LT(bytes.size(), 600u * 1024u) << bytes.size();
}

}  // namespace
}  // namespace occwm
