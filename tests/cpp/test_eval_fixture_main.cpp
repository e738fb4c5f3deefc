// Writes the sequence files the CLI tests run the occwm binary on:
//   OUT/data/{train,val}/*.occseq  a synth-like layout (rooms with in-view masks)
//   OUT/room.occseq                one valid 20-frame sequence with masks
//   OUT/nomask.occseq              valid, 20 frames, no in-view masks
//   OUT/short.occseq               valid, 8 frames (too short for either task)
//   OUT/truncated.occseq           room.occseq cut in half
//   OUT/wrongid.occseq             room.occseq with its file identifier changed
#include <cstdio>
#include <filesystem>
#include <vector>

#include "occwm/file_io.h"
#include "test_eval_helpers.h"

int main(int argc, char** argv) {
  namespace fs = std::filesystem;
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT_DIR\n", argv[0]);
    return 2;
  }
  const fs::path out = argv[1];
  fs::create_directories(out / "data" / "train");
  fs::create_directories(out / "data" / "val");
  using occwm::testing::make_room_sequence;
  const occwm::Sequence room = make_room_sequence(20, "room_a");
  occwm::write_sequence(out / "room.occseq", room, occwm::testing::kFast);
  occwm::write_sequence(out / "data" / "val" / "room_a.occseq", room, occwm::testing::kFast);
  occwm::Sequence b = make_room_sequence(18, "room_b");
  occwm::write_sequence(out / "data" / "val" / "room_b.occseq", b, occwm::testing::kFast);
  occwm::Sequence c = make_room_sequence(17, "room_c");
  c.split = "train";
  occwm::write_sequence(out / "data" / "train" / "room_c.occseq", c, occwm::testing::kFast);
  occwm::write_sequence(out / "nomask.occseq", make_room_sequence(20, "room_nomask", false),
                        occwm::testing::kFast);
  occwm::write_sequence(out / "short.occseq", make_room_sequence(8, "room_short"),
                        occwm::testing::kFast);
  const auto bytes = occwm::encode_sequence(room, occwm::testing::kFast);
  occwm::write_file_atomic(out / "truncated.occseq",
                           std::span<const std::uint8_t>(bytes.data(), bytes.size() / 2));
  std::vector<std::uint8_t> wrong = bytes;
  wrong.erase(wrong.end() - 16, wrong.end());  // no occwm trailer: a file of another kind
  wrong[4] = 'X';
  wrong[5] = 'Y';
  occwm::write_file_atomic(out / "wrongid.occseq", wrong);
  return 0;
}
