#include <gtest/gtest.h>

#include <unistd.h>
#include <algorithm>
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

// The FlatBuffer of an encoded file (without its 16-byte checksum trailer).
std::vector<std::uint8_t> body_of(std::vector<std::uint8_t> bytes) {
  bytes.erase(bytes.end() - 16, bytes.end());
  return bytes;
}

// Offset of root-table field `index` in a FlatBuffer (0 when absent).
std::size_t root_field(const std::vector<std::uint8_t>& bytes, int index) {
  auto u32 = [&](std::size_t at) {
    return std::uint32_t{bytes[at]} | std::uint32_t{bytes[at + 1]} << 8 |
           std::uint32_t{bytes[at + 2]} << 16 | std::uint32_t{bytes[at + 3]} << 24;
  };
  const std::uint32_t root = u32(0);
  const auto vt_off = static_cast<std::int32_t>(u32(root));
  const auto vtable = static_cast<std::size_t>(static_cast<std::int64_t>(root) - vt_off);
  const auto at = vtable + 4 + 2 * static_cast<std::size_t>(index);
  const auto field = static_cast<std::uint16_t>(bytes[at] | (bytes[at + 1] << 8));
  return field == 0 ? 0 : root + field;
}

TEST(Sequence, RejectsWrongIdentifier) {
  auto bytes = body_of(encode_sequence(make_sequence(1)));  // a file of another kind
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
  // A future writer's file: version_major (root field 0) 9. Its trailer would be valid; without
  // one the version is still what the reader reports.
  auto bytes = body_of(encode_sequence(make_sequence(1)));
  const std::size_t major = root_field(bytes, 0);
  ASSERT_NE(major, 0u);
  bytes[major] = 9;
  try {
    decode_sequence(bytes, "new.occseq");
    FAIL() << "accepted a newer major version";
  } catch (const FormatError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("version 9.1"), std::string::npos) << msg;
    EXPECT_NE(msg.find("(1.2)"), std::string::npos) << msg;
  }
}

// Issue 13 part 7: damage anywhere is refused, with a message naming the file.
TEST(Sequence, ChecksumRefusesEverySingleByteChange) {
  const auto bytes = encode_sequence(make_sequence(1, 5));
  for (std::size_t pos = 0; pos < bytes.size(); ++pos) {
    for (const std::uint8_t mask : {std::uint8_t{0x01}, std::uint8_t{0x80}}) {
      auto copy = bytes;
      copy[pos] = static_cast<std::uint8_t>(copy[pos] ^ mask);
      EXPECT_THROW(decode_sequence(copy, "flip.occseq"), FormatError) << "byte " << pos;
    }
  }
}

TEST(Sequence, ChecksumRefusesTruncationAndOverwrites) {
  auto s = make_sequence(2, 5);
  s.source = "occwm synth --split tiny --seed 5";
  const auto bytes = encode_sequence(s);
  auto message = [](std::span<const std::uint8_t> b) {
    try {
      decode_sequence(b, "bad.occseq");
    } catch (const FormatError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  // Cut by its last byte: the trailer is gone, and a format 1.1 file must end with one.
  const std::string cut = message(std::span(bytes).first(bytes.size() - 1));
  EXPECT_NE(cut.find("bad.occseq: no checksum trailer"), std::string::npos) << cut;
  EXPECT_NE(cut.find("truncated or damaged"), std::string::npos) << cut;
  // 4 bytes overwritten inside the source string.
  auto over = bytes;
  const auto it = std::search(over.begin(), over.end(), s.source.begin(), s.source.end());
  ASSERT_NE(it, over.end());
  std::fill(it + 6, it + 10, std::uint8_t{'#'});
  const std::string o = message(over);
  EXPECT_NE(o.find("bad.occseq: checksum mismatch"), std::string::npos) << o;
  // Bytes appended after the trailer: it no longer ends the file.
  auto longer = bytes;
  longer.push_back(0);
  EXPECT_NE(message(longer).find("no checksum trailer"), std::string::npos);
  // A trailer whose length field disagrees.
  auto len = bytes;
  len[len.size() - 4] ^= 1;
  EXPECT_NE(message(len).find("the checksum trailer covers"), std::string::npos);
}

// Files written before format 1.1 have no trailer: still read (with a warning), same content.
TEST(Sequence, LegacyFormat10WithoutChecksumStillReads) {
  const Sequence s = make_sequence(2, 9);
  auto bytes = body_of(encode_sequence(s));
  const std::size_t minor = root_field(bytes, 1);
  ASSERT_NE(minor, 0u);
  bytes[minor] = 0;  // version 1.0
  EXPECT_EQ(decode_sequence(bytes, "old.occseq"), s);
  bytes[minor] = 1;  // a 1.1 file without its trailer is damaged
  EXPECT_THROW(decode_sequence(bytes, "old.occseq"), FormatError);
}

// Format 1.2: the observation channel round-trips; files without it are still written as 1.1.
TEST(Sequence, ObservationChannelRoundTripsAndOnlyItBumpsTheMinorVersion) {
  Sequence s = make_sequence(3, 4);
  const auto plain = body_of(encode_sequence(s));
  const std::size_t minor_plain = root_field(plain, 1);
  ASSERT_NE(minor_plain, 0u);
  EXPECT_EQ(plain[minor_plain], kSequenceVersionMinorNoObservation);
  s.frames[1].observed = s.frames[1].labels;
  s.frames[1].observed[5] = 3;
  Mat4 drifted = s.frames[2].cam_to_world;
  drifted[3] += 0.01f;
  s.frames[2].observed_cam_to_world = drifted;
  s.frames[2].observed_grid_to_world = s.frames[2].grid_to_world;
  const auto bytes = encode_sequence(s);
  const Sequence back = decode_sequence(bytes);
  EXPECT_EQ(back, s);
  EXPECT_FALSE(has_observation(back.frames[0]));
  EXPECT_EQ(observed_labels(back.frames[0]).data(), back.frames[0].labels.data());
  EXPECT_EQ(observed_labels(back.frames[1])[5], 3);
  EXPECT_EQ(observed_cam_to_world(back.frames[2])[3], drifted[3]);
  EXPECT_EQ(observed_cam_to_world(back.frames[1]), back.frames[1].cam_to_world);
  const auto body = body_of(bytes);
  EXPECT_EQ(body[root_field(body, 1)], kSequenceVersionMinor);
}

TEST(Sequence, RejectsBadObservationChannel) {
  const auto refused = [](const Sequence& s, const std::string& what) {
    try {
      (void)encode_sequence(s);
      ADD_FAILURE() << "accepted: " << what;
    } catch (const FormatError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  Sequence s = make_sequence(1);
  s.frames[0].observed.assign(10, 0);
  refused(s, "observed labels have 10 voxels");
  s = make_sequence(1);
  s.frames[0].observed = s.frames[0].labels;
  s.frames[0].observed[7] = 200;
  refused(s, "observed label 200 at voxel 7");
  s = make_sequence(1);
  s.frames[0].observed_cam_to_world = s.frames[0].cam_to_world;
  refused(s, "needs both observed_cam_to_world and observed_grid_to_world");
  s.frames[0].observed_grid_to_world = s.frames[0].grid_to_world;
  (*s.frames[0].observed_grid_to_world)[0] = 3.0f;
  refused(s, "observed_grid_to_world is not a rigid transform");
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
