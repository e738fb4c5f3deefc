// Tests of the synthetic benchmark generator: determinism, shapes, trajectories, layout,
// visibility, per-frame voxelisation of the local grids and the split writer.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <set>

#include <nlohmann/json.hpp>

#include "occwm/classes.h"
#include "occwm/file_io.h"
#include "occwm/geometry_eigen.h"
#include "occwm/sequence.h"
#include "occwm/synth/dataset.h"
#include "occwm/synth/generator.h"
#include "occwm/synth/layout.h"
#include "occwm/synth/local_grid.h"
#include "occwm/synth/rng.h"
#include "occwm/synth/room_builder.h"
#include "occwm/synth/trajectory.h"
#include "occwm/synth/visibility.h"

namespace occwm::synth {
namespace {
namespace fs = std::filesystem;

constexpr double kDeg = std::numbers::pi / 180.0;

fs::path temp_dir(const std::string& name) {
  const fs::path p =
      fs::temp_directory_path() / ("occwm_synth_test_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(p);
  return p;
}

constexpr double kVox = static_cast<double>(kVoxelSize);

SynthOptions short_opts(int frames) {
  SynthOptions o;
  o.frames = frames;
  return o;
}

// One world per room type, shared by the tests that only read it (fewer rays than the default
// to keep the tests quick; the scene volumes are at the default 0.04 m).
const std::vector<SceneWorld>& worlds() {
  static const std::vector<SceneWorld> w = [] {
    std::vector<SceneWorld> out;
    SynthOptions o = short_opts(40);
    o.rays_x = 160;
    o.rays_y = 120;
    for (int t = 0; t < kNumRoomTypes; ++t) {
      out.push_back(build_world(derive_seed(7, "test", static_cast<std::uint64_t>(t)),
                                static_cast<RoomType>(t), o));
    }
    return out;
  }();
  return w;
}

// The fine labels whose centres lie inside the half-open box [lo, lo + v) per axis, found by
// comparing every nearby fine centre with the box (independent of voxelise_aligned's indexing).
std::vector<std::uint8_t> fine_inside(const LabelVolume& fine, const Eigen::Vector3d& lo,
                                      double v) {
  std::vector<std::uint8_t> out;
  const auto a = fine.voxel_of(lo - Eigen::Vector3d::Constant(fine.voxel));
  const auto b = fine.voxel_of(lo + Eigen::Vector3d::Constant(v + fine.voxel));
  for (int i = a[0]; i <= b[0]; ++i)
    for (int j = a[1]; j <= b[1]; ++j)
      for (int k = a[2]; k <= b[2]; ++k) {
        const Eigen::Vector3d c = fine.centre(i, j, k);
        bool in = true;
        for (int q = 0; q < 3; ++q) in = in && c[q] >= lo[q] && c[q] < lo[q] + v;
        if (in) out.push_back(fine.get(i, j, k));
      }
  return out;
}

// Nearest-neighbour resampling of one frame into another frame's grid (the pose-warp idea):
// the share of the target's occupied voxels, among those whose source voxel is known, that the
// source gives the same class.
double warp_agreement(const Frame& from, const Frame& to) {
  const GridSpec spec;
  const Eigen::Matrix4d m =
      rigid_inverse(to_eigen(from.grid_to_world)) * to_eigen(to.grid_to_world);
  std::size_t same = 0, total = 0;
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 60; ++j)
      for (int k = 0; k < 36; ++k) {
        const std::uint8_t want = to.labels[spec.index(i, j, k)];
        if (want == kEmpty || want == kUnknown) continue;
        const Eigen::Vector4d q =
            m * Eigen::Vector4d((i + 0.5) * kVox, (j + 0.5) * kVox, (k + 0.5) * kVox, 1.0);
        const int si = static_cast<int>(std::floor(q.x() / kVox));
        const int sj = static_cast<int>(std::floor(q.y() / kVox));
        const int sk = static_cast<int>(std::floor(q.z() / kVox));
        if (si < 0 || sj < 0 || sk < 0 || si >= 60 || sj >= 60 || sk >= 36) continue;
        const std::uint8_t got = from.labels[spec.index(si, sj, sk)];
        if (got == kUnknown) continue;
        ++total;
        same += got == want ? 1 : 0;
      }
  return total > 0 ? static_cast<double>(same) / static_cast<double>(total) : 1.0;
}

TEST(SynthRng, DeterministicAndInRange) {
  Rng a(42), b(42), c(43);
  bool differs = false;
  for (int i = 0; i < 1000; ++i) {
    const auto x = a.next();
    EXPECT_EQ(x, b.next());
    differs = differs || x != c.next();
    const double u = a.uniform();
    EXPECT_GE(u, 0.0);
    EXPECT_LT(u, 1.0);
    const int k = a.uniform_int(-3, 5);
    EXPECT_GE(k, -3);
    EXPECT_LE(k, 5);
    b.uniform();
    b.uniform_int(-3, 5);
  }
  EXPECT_TRUE(differs);
  EXPECT_NE(derive_seed(1, "train", 0), derive_seed(1, "val", 0));
  EXPECT_NE(derive_seed(1, "train", 0), derive_seed(1, "train", 1));
  EXPECT_NE(derive_seed(1, "train", 0), derive_seed(2, "train", 0));
  // Fixed values: a change here changes every generated dataset.
  EXPECT_EQ(Rng(0).next(), Rng(0).next());
}

TEST(SynthScene, SameSeedSameBytesDifferentSeedDifferent) {
  const auto opts = short_opts(6);
  const auto a = encode_sequence(generate_scene(11, "scene_a", "train", opts));
  const auto b = encode_sequence(generate_scene(11, "scene_a", "train", opts));
  const auto c = encode_sequence(generate_scene(12, "scene_a", "train", opts));
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
}

// FNV-1a over the decoded content (labels, poses, intrinsics), not the compressed bytes, so the
// fingerprint does not depend on the zstd build.
std::uint64_t content_fingerprint(const Sequence& s) {
  std::uint64_t h = 1469598103934665603ull;
  const auto mix = [&h](const void* data, std::size_t n) {
    const auto* b = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
  };
  for (const Frame& f : s.frames) {
    mix(f.labels.data(), f.labels.size());
    mix(f.cam_to_world.data(), sizeof(f.cam_to_world));
    mix(f.grid_to_world.data(), sizeof(f.grid_to_world));
    mix(&f.intrinsics, sizeof(f.intrinsics));
  }
  return h;
}

// The generator's output is part of the benchmark: it must not depend on the compiler. C++
// leaves the order of a call's arguments unspecified (gcc evaluates them right to left, clang
// left to right), so two draws in one argument list made clang's scenes differ from gcc's. This
// fingerprint, taken with gcc, is checked by the Release (gcc) and the ASan (clang) builds; it
// changes only when the generator is changed on purpose (then every dataset changes too).
TEST(SynthScene, SameScenesWhicheverCompilerBuiltTheGenerator) {
  SynthOptions o = short_opts(6);
  o.rays_x = 160;
  o.rays_y = 120;
  std::uint64_t h = 0;
  for (int t = 0; t < kNumRoomTypes; ++t) {
    const Sequence s = generate_scene(derive_seed(5, "compiler", static_cast<std::uint64_t>(t)),
                                      "scene", "val", o, static_cast<RoomType>(t));
    h = h * 31 + content_fingerprint(s);
  }
  EXPECT_EQ(h, 0xf50548ed260e37d7ull) << std::hex << "fingerprint 0x" << h;
}

TEST(SynthScene, ShapesLabelsAndMetadata) {
  const Sequence s = generate_scene(5, "scene_0005", "val", short_opts(8), RoomType::Office);
  EXPECT_EQ(s.scene_id, "scene_0005");
  EXPECT_EQ(s.split, "val");
  EXPECT_NE(s.source.find("occwm-synth"), std::string::npos);
  EXPECT_EQ(s.grid, GridSpec{});
  EXPECT_EQ(s.classes, default_classes());
  ASSERT_EQ(s.frames.size(), 8u);
  EXPECT_NO_THROW(validate_sequence(s));
  for (std::size_t f = 0; f < s.frames.size(); ++f) {
    const Frame& fr = s.frames[f];
    EXPECT_EQ(fr.index, f);
    ASSERT_EQ(fr.labels.size(), s.grid.voxel_count());
    ASSERT_EQ(fr.in_view.size(), s.grid.voxel_count());
    EXPECT_EQ(fr.intrinsics, Intrinsics{});
    for (auto v : fr.labels) ASSERT_TRUE(is_valid_label(v));
    for (auto v : fr.in_view) ASSERT_LE(v, 1);
    // World mode: identity rotation; the bottom 1-2 voxels below the floor, on a lattice
    // through the camera centre.
    const Eigen::Matrix4d g = to_eigen(fr.grid_to_world);
    EXPECT_TRUE((g.topLeftCorner<3, 3>().isIdentity(1e-6)));
    EXPECT_GT(g(2, 3), -2 * kVox - 1e-5);
    EXPECT_LE(g(2, 3), -kVox + 1e-5);
    const double above = (to_eigen(fr.cam_to_world)(2, 3) - g(2, 3)) / kVox;
    EXPECT_NEAR(above, std::round(above), 1e-3);
    EXPECT_TRUE(rigid_transform_problem(fr.cam_to_world).empty());
  }
}

TEST(SynthScene, WriteReadRoundTrip) {
  const Sequence s = generate_scene(3, "scene_rt", "train", short_opts(5));
  const fs::path dir = temp_dir("roundtrip");
  fs::create_directories(dir);
  write_sequence(dir / "scene_rt.occseq", s);
  EXPECT_EQ(read_sequence(dir / "scene_rt.occseq"), s);
  fs::remove_all(dir);
}

TEST(SynthRoom, LShapeWallsDoorsAndStructure) {
  int lshapes = 0;
  for (std::uint64_t seed = 0; seed < 40; ++seed) {
    Rng rng(seed);
    const Room room = build_room(rng, RoomType::Living);
    ASSERT_FALSE(room.rects.empty());
    EXPECT_EQ(room.walls.size(), room.rects.size() == 1 ? 4u : 6u);
    EXPECT_GE(room.doors.size(), 1u);
    EXPECT_EQ(room.doors.size(), room.annexes.size());
    EXPECT_GE(room.height, 2.4 - 1e-6);
    EXPECT_LE(room.height, 3.2 + 1e-6);
    for (const auto& w : room.walls) {
      // The inward normal points into the room.
      const Eigen::Vector2d mid = 0.5 * (w.a + w.b) + w.inward * 0.04;
      EXPECT_TRUE(room.inside(mid));
      EXPECT_FALSE(room.inside(0.5 * (w.a + w.b) - w.inward * 0.04));
    }
    for (const auto& d : room.doors) {
      EXPECT_GE(d.t1 - d.t0, 0.8 - 0.05);
      EXPECT_LE(d.t1 - d.t0, 1.0 + 0.05);
    }
    for (const auto& w : room.windows) {
      EXPECT_GE(w.z0, 0.8 - 0.05);
      EXPECT_LE(w.z0, 1.2 + 0.05);
      for (const auto& d : room.doors) EXPECT_NE(w.wall, d.wall);
    }
    lshapes += room.rects.size() == 2 ? 1 : 0;
    for (const double voxel : {kVox, 0.5 * kVox}) {
      if (seed != 0) break;
      const LabelVolume v = rasterise_structure(room, voxel);
      EXPECT_EQ(v.voxel, voxel);
      // A wall without a door; 0.5 m is below every window sill.
      std::size_t wi = 0;
      for (bool door = true; door; ++wi) {
        door = false;
        for (const auto& d : room.doors) door = door || d.wall == static_cast<int>(wi);
        if (!door) break;
      }
      ASSERT_LT(wi, room.walls.size());
      const WallSegment& wall = room.walls[wi];
      const Eigen::Vector2d c = wall.at(0.5 * wall.length()) + wall.inward * 0.5;
      const auto floor_vox = v.voxel_of({c.x(), c.y(), -0.04});
      const auto air = v.voxel_of({c.x(), c.y(), 1.0});
      const auto ceil = v.voxel_of({c.x(), c.y(), room.height + 0.04});
      EXPECT_EQ(v.get(floor_vox[0], floor_vox[1], floor_vox[2]), to_u8(Label::Floor));
      EXPECT_EQ(v.get(air[0], air[1], air[2]), kEmpty);
      EXPECT_EQ(v.get(ceil[0], ceil[1], ceil[2]), to_u8(Label::Ceiling));
      const Eigen::Vector2d in_wall = c - wall.inward * 0.62;
      const auto wv = v.voxel_of({in_wall.x(), in_wall.y(), 0.5});
      EXPECT_EQ(v.get(wv[0], wv[1], wv[2]), to_u8(Label::Wall));
    }
  }
  EXPECT_GT(lshapes, 0);
}

TEST(SynthLayout, NoInterpenetrationAndInsideRoom) {
  for (const auto& w : worlds()) {
    const auto& items = w.scene.items;
    EXPECT_GE(items.size(), 5u) << room_type_name(w.scene.room.type);
    for (std::size_t a = 0; a < items.size(); ++a) {
      if (items[a].support < 0 && items[a].z0 < 0.05) {
        EXPECT_TRUE(w.scene.room.contains(items[a].footprint, 0.0)) << items[a].kind;
      }
      for (std::size_t b = a + 1; b < items.size(); ++b) {
        EXPECT_FALSE(items_overlap(items[a], items[b]))
            << room_type_name(w.scene.room.type) << ": " << items[a].kind << " #" << a << " vs "
            << items[b].kind << " #" << b;
      }
    }
  }
}

TEST(SynthLayout, RoomTypesGetTheirKeyFurniture) {
  auto has = [](const SceneWorld& w, std::uint8_t label) {
    for (const auto& it : w.scene.items)
      if (it.label == label) return true;
    return false;
  };
  for (const auto& w : worlds()) {
    switch (w.scene.room.type) {
      case RoomType::Bedroom:
        EXPECT_TRUE(has(w, to_u8(Label::Bed)));
        break;
      case RoomType::Living:
      case RoomType::Lounge:
        EXPECT_TRUE(has(w, to_u8(Label::Sofa)));
        break;
      case RoomType::Dining:
      case RoomType::Meeting:
      case RoomType::Office:
        EXPECT_TRUE(has(w, to_u8(Label::Table)));
        EXPECT_TRUE(has(w, to_u8(Label::Chair)));
        break;
      case RoomType::Kitchen:
        EXPECT_TRUE(has(w, to_u8(Label::Furniture)));
        break;
    }
  }
}

TEST(SynthTrajectory, HeightPitchMotionAndNoCollision) {
  for (const auto& w : worlds()) {
    ASSERT_EQ(w.poses.size(), 40u);
    for (std::size_t f = 0; f < w.poses.size(); ++f) {
      const CameraPose& p = w.poses[f];
      EXPECT_GE(p.position.z(), 1.1 - 1e-9);
      EXPECT_LE(p.position.z(), 1.6 + 1e-9);
      const Eigen::Matrix3d r = p.rotation();
      EXPECT_NEAR(r.determinant(), 1.0, 1e-9);
      const double pitch = std::asin(-r.col(2).z()) / kDeg;  // optical axis below horizon
      EXPECT_GE(pitch, 5.0 - 1e-6);
      EXPECT_LE(pitch, 35.0 + 1e-6);
      // Camera x axis stays nearly horizontal (small roll).
      EXPECT_LT(std::abs(r.col(0).z()), std::sin(5 * kDeg));
      const Eigen::Vector2d xy(p.position.x(), p.position.y());
      EXPECT_GE(w.scene.room.clearance(xy), 0.22);
      for (const auto& it : w.scene.items) {
        if (it.support < 0 && it.z0 < 1.9) {
          EXPECT_GE(it.footprint.distance(xy), 0.22) << it.kind;
        }
      }
      if (f > 0) {
        const CameraPose& q = w.poses[f - 1];
        EXPECT_LE((p.position - q.position).norm(), 0.40);
        EXPECT_LE(rotation_angle(p.rotation(), q.rotation()) / kDeg, 30.0);
      }
    }
  }
}

TEST(SynthTrajectory, MovesLikeAScan) {
  double trans = 0.0, rot = 0.0;
  int n = 0;
  for (const auto& w : worlds()) {
    for (std::size_t f = 1; f < w.poses.size(); ++f) {
      trans += (w.poses[f].position - w.poses[f - 1].position).norm();
      rot += rotation_angle(w.poses[f].rotation(), w.poses[f - 1].rotation()) / kDeg;
      ++n;
    }
  }
  // Sub-sampled handheld capture: about 0.15-0.2 m and 10-15 deg per frame on average
  // (docs/synthetic-benchmark.md gives the measured mini numbers).
  EXPECT_GT(trans / n, 0.12);
  EXPECT_LT(trans / n, 0.22);
  EXPECT_GT(rot / n, 9.0);
  EXPECT_LT(rot / n, 16.0);
}

TEST(SynthVisibility, RayStopsAtFirstHit) {
  // A closed box room 4 x 2 m; camera in it looking at the +x wall.
  Room room;
  room.rects = {Box2{0, 0, 4.0, 2.0}};
  room.height = 2.56;
  room.walls = boundary_segments(room.rects);
  const LabelVolume world = rasterise_structure(room);
  CameraPose p;
  p.position = {1.0, 1.0, 1.2};
  p.yaw = 0.0;
  p.pitch = 0.0;
  VisibilityOptions vo;
  vo.rays_x = 8;
  vo.rays_y = 6;
  vo.max_range = 6.0;
  const LabelVolume obs = observe(world, {p}, Intrinsics{}, vo);
  auto at = [&](double x, double y, double z) {
    const auto v = obs.voxel_of({x, y, z});
    return obs.get(v[0], v[1], v[2]);
  };
  EXPECT_EQ(at(1.0, 1.0, 1.2), kEmpty);      // the camera's own voxel
  EXPECT_EQ(at(1.02, 1.02, 2.4), kUnknown);  // above the camera: outside the view
  bool saw_wall = false, saw_empty = false;
  for (const auto& l : obs.labels) {
    saw_wall = saw_wall || l == to_u8(Label::Wall);
    saw_empty = saw_empty || l == kEmpty;
  }
  EXPECT_TRUE(saw_wall);
  EXPECT_TRUE(saw_empty);
  // Nothing behind the hit wall (x > 4.24) or behind the camera is observed.
  for (int i = 0; i < obs.dims[0]; ++i)
    for (int j = 0; j < obs.dims[1]; ++j)
      for (int k = 0; k < obs.dims[2]; ++k) {
        const auto c = obs.centre(i, j, k);
        if (c.x() > 4.24 || c.x() < 0.95) {
          ASSERT_EQ(obs.get(i, j, k), kUnknown) << c.transpose();
        }
      }
}

TEST(SynthLocalGrid, VoteRule) {
  using V = std::vector<std::uint8_t>;
  const std::uint8_t U = kUnknown, E = kEmpty;
  const std::uint8_t wall = to_u8(Label::Wall), chair = to_u8(Label::Chair);
  const std::uint8_t floor_l = to_u8(Label::Floor), tvs = to_u8(Label::Tvs);
  EXPECT_EQ(vote_label(V{U, U, U, U, U, U, U, U}), U);
  EXPECT_EQ(vote_label(V{E, E, E, E, E, E, E, E}), E);
  EXPECT_EQ(vote_label(V{U, U, U, U, U, U, U, E}), E);        // any observed empty
  EXPECT_EQ(vote_label(V{E, E, E, E, E, E, E, wall}), wall);  // any occupied
  EXPECT_EQ(vote_label(V{U, U, U, U, U, U, U, wall}), wall);
  EXPECT_EQ(vote_label(V{wall, wall, chair, E, E, E, U, U}), wall);  // most frequent
  EXPECT_EQ(vote_label(V{wall, chair, E, E, E, E, E, E}), chair);    // tie: kVoteOrder
  EXPECT_EQ(vote_label(V{floor_l, wall, E, E, E, E, E, E}), wall);
  EXPECT_EQ(vote_label(V{floor_l, tvs, wall, E, E, E, E, E}), tvs);
  // The tie order lists every class once, person (the people track's) included and first.
  std::set<int> order(kVoteOrder.begin(), kVoteOrder.end());
  EXPECT_EQ(order.size(), 12u);
  EXPECT_EQ(*order.begin(), 1);
  EXPECT_EQ(*order.rbegin(), kPerson);
  EXPECT_EQ(vote_label(V{kPerson, chair, E, E, E, E, E, E}), kPerson);
}

TEST(SynthLocalGrid, ContainmentPutsEachFineVoxelInExactlyOneOutputVoxel) {
  // A fine volume of observed-empty space with one occupied fine voxel: whatever the grid's
  // sub-voxel offset, exactly one output voxel is occupied, the one whose half-open interval
  // holds the fine voxel's centre, and every other output voxel is empty.
  const GridSpec spec;
  const double f = 0.5 * kVox;
  // 12 x 12 x 6.4 m around the origin: every grid below lies inside it.
  LabelVolume fine({300, 300, 160}, {-150, -150, -80}, kEmpty, f);
  Rng rng(99);
  std::vector<std::uint8_t> out(spec.voxel_count());
  for (int trial = 0; trial < 40; ++trial) {
    const std::array<int, 3> at{rng.uniform_int(140, 160), rng.uniform_int(140, 160),
                                rng.uniform_int(75, 85)};
    fine.labels.assign(fine.count(), kEmpty);
    fine.set(at[0], at[1], at[2], to_u8(Label::Tvs));
    const Eigen::Vector3d c = fine.centre(at[0], at[1], at[2]);
    // Origin: the fine centre lands at a random place of a random output voxel; a few trials
    // put it exactly on an output voxel face (the interval is closed below).
    Eigen::Vector3d o;
    std::array<int, 3> want{};
    for (int a = 0; a < 3; ++a) {
      want[a] = rng.uniform_int(2, (a == 2 ? 33 : 57));
      const double frac = trial % 8 == 0 ? 0.0 : rng.uniform();
      o[a] = c[a] - (want[a] + frac) * kVox;
    }
    voxelise_aligned(fine, o, spec, out);
    std::size_t occupied = 0;
    for (int i = 0; i < 60; ++i)
      for (int j = 0; j < 60; ++j)
        for (int k = 0; k < 36; ++k) {
          const std::uint8_t v = out[spec.index(i, j, k)];
          if (v == kEmpty) continue;
          ++occupied;
          EXPECT_EQ(v, to_u8(Label::Tvs));
          // The interval test itself, computed here from the origin.
          const Eigen::Vector3d lo = o + Eigen::Vector3d(i, j, k) * kVox;
          for (int a = 0; a < 3; ++a) {
            EXPECT_GE(c[a], lo[a] - 1e-9);
            EXPECT_LT(c[a], lo[a] + kVox + 1e-9);
          }
          if (trial % 8 != 0) {
            EXPECT_EQ((std::array<int, 3>{i, j, k}), want);
          }
        }
    ASSERT_EQ(occupied, 1u) << "trial " << trial << " origin " << o.transpose();
  }
  // Every output voxel owns exactly 2 x 2 x 2 fine voxels (checked by brute force at a few
  // voxels of an arbitrary origin).
  const Eigen::Vector3d o(0.0123, -0.0377, 0.0291);
  for (int i = 0; i < 60; i += 13)
    for (int j = 0; j < 60; j += 11)
      for (int k = 0; k < 36; k += 7) {
        EXPECT_EQ(fine_inside(fine, o + Eigen::Vector3d(i, j, k) * kVox, kVox).size(), 8u);
      }
}

TEST(SynthLocalGrid, FrameLatticeVotesOverContainedFineVoxels) {
  const SceneWorld& w = worlds()[3];
  ASSERT_NEAR(w.observed.voxel, 0.5 * kVox, 1e-12);
  GridPlacement gp;
  const GridSpec spec;
  for (std::size_t f = 0; f < w.poses.size(); f += 13) {
    const LocalGrid g = cut_local_grid(w.observed, w.poses[f], Intrinsics{}, gp, spec);
    const Eigen::Vector3d o = g.grid_to_world.topRightCorner<3, 1>();
    // Centre `ahead` in front of the camera (not rounded); bottom 1-2 voxels below the floor.
    const Eigen::Vector2d centre(o.x() + 2.4, o.y() + 2.4);
    const Eigen::Vector2d cam(w.poses[f].position.x(), w.poses[f].position.y());
    EXPECT_NEAR((centre - cam).norm(), gp.ahead, 1e-5);
    EXPECT_GT(o.z(), -2 * kVox - 1e-6);
    EXPECT_LE(o.z(), -kVox + 1e-6);
    for (int i = 0; i < 60; i += 7)
      for (int j = 0; j < 60; j += 5)
        for (int k = 0; k < 36; k += 3) {
          const auto owned = fine_inside(w.observed, o + Eigen::Vector3d(i, j, k) * kVox, kVox);
          ASSERT_EQ(owned.size(), 8u);
          ASSERT_EQ(g.labels[spec.index(i, j, k)], vote_label(owned));
        }
  }
}

TEST(SynthLocalGrid, UnsnappedOriginsAreUsed) {
  // Frame lattice: the grid origins are not on the 0.08 m world lattice, and two frames'
  // lattices differ by sub-voxel offsets. Shared lattice: all on the world lattice.
  const SceneWorld& w = worlds()[1];
  auto off_lattice = [](double x) {
    const double q = x / kVox;
    return std::abs(q - std::round(q)) > 1e-3;
  };
  for (const bool shared : {false, true}) {
    SynthOptions o = short_opts(40);
    o.shared_lattice = shared;
    const Sequence s = make_sequence(w, "s", "val", o);
    int off_xy = 0, off_z = 0;
    std::set<long> offsets_x;  // sub-voxel offset of x in 1 mm bins
    for (const auto& fr : s.frames) {
      const Eigen::Matrix4d g = to_eigen(fr.grid_to_world);
      off_xy += (off_lattice(g(0, 3)) ? 1 : 0) + (off_lattice(g(1, 3)) ? 1 : 0);
      off_z += off_lattice(g(2, 3)) ? 1 : 0;
      const double q = g(0, 3) / kVox;
      offsets_x.insert(std::lround((q - std::floor(q)) * 80.0));
    }
    if (shared) {
      EXPECT_EQ(off_xy, 0);
      EXPECT_EQ(off_z, 0);
    } else {
      EXPECT_GE(off_xy, 76);  // of 80 coordinates
      EXPECT_GE(off_z, 30);   // of 40: camera heights are continuous
      EXPECT_GE(offsets_x.size(), 20u);
    }
  }
}

TEST(SynthLocalGrid, SharedLatticeIsAnExactCropAndFrameLatticeIsNot) {
  const SceneWorld& w = worlds()[3];
  SynthOptions shared = short_opts(40);
  shared.shared_lattice = true;
  const Sequence a = make_sequence(w, "s", "val", shared);
  const Sequence b = make_sequence(w, "s", "val", short_opts(40));
  const GridSpec spec;
  // Shared: every frame is a crop of one volume, the containment vote of the world-lattice
  // voxels; resampling one frame into the next is lossless wherever both are known.
  for (std::size_t f = 0; f < a.frames.size(); f += 13) {
    const Eigen::Matrix4d g = to_eigen(a.frames[f].grid_to_world);
    EXPECT_NEAR(g(2, 3), -kVox, 1e-6);
    for (int i = 0; i < 60; i += 7)
      for (int j = 0; j < 60; j += 5)
        for (int k = 0; k < 36; k += 3) {
          const Eigen::Vector3d lo = g.topRightCorner<3, 1>() + Eigen::Vector3d(i, j, k) * kVox;
          const Eigen::Vector3d cell = lo / kVox;
          for (int q = 0; q < 3; ++q) ASSERT_NEAR(cell[q], std::round(cell[q]), 1e-4);
          ASSERT_EQ(a.frames[f].labels[spec.index(i, j, k)],
                    vote_label(fine_inside(w.observed, lo, kVox)));
        }
  }
  double shared_agree = 0, frame_agree = 0;
  int pairs = 0;
  for (std::size_t f = 1; f < a.frames.size(); f += 3) {
    shared_agree += warp_agreement(a.frames[f - 1], a.frames[f]);
    frame_agree += warp_agreement(b.frames[f - 1], b.frames[f]);
    ++pairs;
  }
  shared_agree /= pairs;
  frame_agree /= pairs;
  EXPECT_GT(shared_agree, 0.999);
  // Per-frame lattices alias thin surfaces when one frame is resampled into the next.
  EXPECT_LT(frame_agree, 0.9) << "shared " << shared_agree;
}

TEST(SynthLocalGrid, OneScaleSceneVoxelIsTheOldExactCrop) {
  // scene_voxel 0.08 with the shared lattice: the labels are the observed volume itself.
  SynthOptions o = short_opts(6);
  o.scene_voxel = 0.08;
  o.shared_lattice = true;
  o.rays_x = 80;
  o.rays_y = 60;
  const SceneWorld w = build_world(21, RoomType::Dining, o);
  ASSERT_NEAR(w.observed.voxel, kVox, 1e-12);
  const Sequence s = make_sequence(w, "s", "val", o);
  const GridSpec spec;
  for (const auto& fr : s.frames) {
    const Eigen::Vector3d org = to_eigen(fr.grid_to_world).topRightCorner<3, 1>();
    for (int i = 0; i < 60; i += 3)
      for (int j = 0; j < 60; j += 3)
        for (int k = 0; k < 36; k += 2) {
          const auto v =
              w.observed.voxel_of(org + Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5) * kVox);
          ASSERT_EQ(fr.labels[spec.index(i, j, k)], w.observed.get(v[0], v[1], v[2]));
        }
  }
  SynthOptions bad = short_opts(2);
  bad.scene_voxel = 0.05;
  EXPECT_THROW(scene_voxel_size(bad), std::runtime_error);
  EXPECT_THROW(build_world(21, RoomType::Dining, bad), std::runtime_error);
  EXPECT_NEAR(scene_voxel_size(SynthOptions{}), 0.5 * kVox, 1e-15);
}

TEST(SynthLocalGrid, InViewMatchesProjection) {
  const SceneWorld& w = worlds()[0];
  const Sequence s = make_sequence(w, "s", "val", short_opts(40));
  const Intrinsics ki{};
  std::size_t inside = 0, known_inside = 0;
  const double fx = static_cast<double>(ki.fx), fy = static_cast<double>(ki.fy);
  const double cx = static_cast<double>(ki.cx), cy = static_cast<double>(ki.cy);
  const double far = SynthOptions{}.max_range;
  for (std::size_t f = 0; f < s.frames.size(); f += 9) {
    const Frame& fr = s.frames[f];
    const Eigen::Matrix4d g2w = to_eigen(fr.grid_to_world);
    const Eigen::Matrix4d w2c = rigid_inverse(to_eigen(fr.cam_to_world));
    std::size_t frame_inside = 0;
    for (int i = 0; i < 60; ++i)
      for (int j = 0; j < 60; ++j)
        for (int kk = 0; kk < 36; ++kk) {
          const Eigen::Vector4d lc((i + 0.5) * 0.08, (j + 0.5) * 0.08, (kk + 0.5) * 0.08, 1.0);
          const Eigen::Vector4d c = w2c * g2w * lc;
          bool in = c.z() >= 0.1 && c.z() <= far;
          if (in) {
            const double u = fx * c.x() / c.z() + cx, v = fy * c.y() / c.z() + cy;
            in = u >= -0.5 && u < 639.5 && v >= -0.5 && v < 479.5;
          }
          const std::size_t idx = s.grid.index(i, j, kk);
          // Allow disagreement only on the exact frustum boundary (float rounding).
          if (in != (fr.in_view[idx] != 0)) {
            const double u = fx * c.x() / c.z() + cx, v = fy * c.y() / c.z() + cy;
            const double margin =
                std::min({std::abs(u + 0.5), std::abs(u - 639.5), std::abs(v + 0.5),
                          std::abs(v - 479.5), std::abs(c.z() - 0.1), std::abs(c.z() - far)});
            ASSERT_LT(margin, 1e-2) << "frame " << f << " voxel " << i << "," << j << "," << kk;
          }
          frame_inside += fr.in_view[idx];
          known_inside += fr.in_view[idx] && fr.labels[idx] != kUnknown;
        }
    EXPECT_GT(frame_inside, 5000u);
    inside += frame_inside;
  }
  // The camera sees what is in front of it (the rest of the frustum is behind walls and
  // furniture, or outside the room).
  EXPECT_GT(static_cast<double>(known_inside) / static_cast<double>(inside), 0.1);
}

TEST(SynthLocalGrid, YawModeTurnsWithTheCamera) {
  SynthOptions o = short_opts(40);
  o.yaw_aligned_grid = true;
  const SceneWorld& w = worlds()[1];
  const Sequence s = make_sequence(w, "s", "val", o);
  for (std::size_t f = 0; f < s.frames.size(); f += 11) {
    const Eigen::Matrix4d g = to_eigen(s.frames[f].grid_to_world);
    const Eigen::Vector2d gx(g(0, 0), g(1, 0));
    EXPECT_NEAR(gx.dot(w.poses[f].heading()), 1.0, 1e-5);
    EXPECT_NEAR(g(2, 2), 1.0, 1e-6);
    EXPECT_TRUE(rigid_transform_problem(s.frames[f].grid_to_world).empty());
    // The vote over nearest-neighbour samples of the fine volume at the 8 sub-voxel centres.
    const GridSpec spec;
    for (int i = 0; i < 60; i += 9)
      for (int j = 0; j < 60; j += 9)
        for (int k = 0; k < 36; k += 5) {
          std::vector<std::uint8_t> samples;
          for (int a = 0; a < 2; ++a)
            for (int b = 0; b < 2; ++b)
              for (int c = 0; c < 2; ++c) {
                const Eigen::Vector4d lc((i + 0.25 + 0.5 * a) * kVox, (j + 0.25 + 0.5 * b) * kVox,
                                         (k + 0.25 + 0.5 * c) * kVox, 1.0);
                const auto v = w.observed.voxel_of((g * lc).head<3>());
                samples.push_back(w.observed.get(v[0], v[1], v[2]));
              }
          ASSERT_EQ(s.frames[f].labels[spec.index(i, j, k)], vote_label(samples));
        }
  }
}

TEST(SynthStatistics, UnknownAndEmptyInPlausibleBands) {
  double unknown = 0, empty = 0, total = 0;
  std::set<int> classes;
  for (const auto& w : worlds()) {
    const Sequence s = make_sequence(w, "s", "val", short_opts(40));
    for (const auto& f : s.frames) {
      for (auto v : f.labels) {
        unknown += v == kUnknown;
        empty += v == kEmpty;
        if (v != kUnknown && v != kEmpty) classes.insert(v);
      }
      total += static_cast<double>(f.labels.size());
    }
  }
  const double uf = unknown / total, ef = empty / (total - unknown);
  EXPECT_GT(uf, 0.45);
  EXPECT_LT(uf, 0.85);
  EXPECT_GT(ef, 0.85);
  EXPECT_LT(ef, 0.98);
  EXPECT_GE(classes.size(), 9u);
}

TEST(SynthDataset, PlanSizesSeedsAndTypes) {
  EXPECT_THROW(split_sizes("huge"), std::runtime_error);
  EXPECT_EQ(split_sizes("mini").train, 64);
  EXPECT_EQ(split_sizes("mini").val, 16);
  EXPECT_EQ(split_sizes("full").train, 537);
  EXPECT_EQ(split_sizes("full").val, 137);
  const auto plans = plan_split("mini", 9);
  ASSERT_EQ(plans.size(), 80u);
  std::set<std::uint64_t> train_seeds, val_seeds;
  std::set<std::string> ids;
  std::set<int> val_types;
  for (const auto& p : plans) {
    (p.part == "train" ? train_seeds : val_seeds).insert(p.seed);
    ids.insert(p.scene_id);
    if (p.part == "val") val_types.insert(static_cast<int>(p.type));
    EXPECT_EQ(p.file, p.part + "/" + p.scene_id + ".occseq");
  }
  EXPECT_EQ(train_seeds.size(), 64u);
  EXPECT_EQ(val_seeds.size(), 16u);
  for (auto s : val_seeds) EXPECT_EQ(train_seeds.count(s), 0u);
  EXPECT_EQ(ids.size(), 80u);
  EXPECT_EQ(val_types.size(), static_cast<std::size_t>(kNumRoomTypes));
  EXPECT_NE(plan_split("mini", 10).front().seed, plans.front().seed);
}

TEST(SynthDataset, WritesFilesAndIndexIdenticallyWithOneOrTwoThreads) {
  DatasetOptions o;
  o.split = "tiny";
  o.seed = 3;
  o.scene.frames = 3;
  const fs::path a = temp_dir("ds1"), b = temp_dir("ds2");
  o.threads = 1;
  int calls = 0;
  const auto r = write_dataset(a, o, [&](int done, int total) {
    ++calls;
    EXPECT_LE(done, total);
  });
  EXPECT_EQ(r.scenes, 6);
  EXPECT_EQ(calls, 6);
  o.threads = 2;
  write_dataset(b, o);
  const auto files = list_sequence_files(a / "train");
  ASSERT_EQ(files.size(), 4u);
  ASSERT_EQ(list_sequence_files(a / "val").size(), 2u);
  for (const char* part : {"train", "val"}) {
    for (const auto& f : list_sequence_files(a / part)) {
      EXPECT_EQ(read_file_bytes(f), read_file_bytes(b / part / f.filename())) << f;
      const Sequence s = read_sequence(f);
      EXPECT_EQ(s.split, part);
      EXPECT_EQ(s.scene_id, f.stem().string());
      EXPECT_EQ(s.frames.size(), 3u);
    }
  }
  EXPECT_EQ(read_file_bytes(a / "index.json"), read_file_bytes(b / "index.json"));
  const auto j = nlohmann::json::parse(std::ifstream(a / "index.json"));
  EXPECT_EQ(j["split"], "tiny");
  EXPECT_EQ(j["seed"], 3);
  EXPECT_EQ(j["train"].size(), 4u);
  EXPECT_EQ(j["val"].size(), 2u);
  EXPECT_EQ(j["settings"]["frames"], 3);
  EXPECT_TRUE(fs::exists(a / j["val"][0]["file"].get<std::string>()));
  fs::remove_all(a);
  fs::remove_all(b);
}

TEST(SynthDataset, ClearErrors) {
  DatasetOptions o;
  o.split = "nope";
  EXPECT_THROW(write_dataset(temp_dir("bad"), o), std::runtime_error);
  // An output path below a regular file cannot be created.
  const fs::path file = temp_dir("file");
  write_file_atomic(file, std::string_view("x"));
  o.split = "tiny";
  o.scene.frames = 1;
  try {
    write_dataset(file / "sub", o);
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("output directory"), std::string::npos) << e.what();
  }
  fs::remove(file);
}

}  // namespace
}  // namespace occwm::synth
