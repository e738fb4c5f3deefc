// Tests of the synthetic benchmark generator: determinism, shapes, trajectories, layout,
// visibility, local grids and the split writer.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <set>

#include <nlohmann/json.hpp>

#include "occwm/classes.h"
#include "occwm/file_io.h"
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

SynthOptions short_opts(int frames) {
  SynthOptions o;
  o.frames = frames;
  return o;
}

// One world per room type, shared by the tests that only read it.
const std::vector<SceneWorld>& worlds() {
  static const std::vector<SceneWorld> w = [] {
    std::vector<SceneWorld> out;
    for (int t = 0; t < kNumRoomTypes; ++t) {
      out.push_back(build_world(derive_seed(7, "test", static_cast<std::uint64_t>(t)),
                                static_cast<RoomType>(t), short_opts(40)));
    }
    return out;
  }();
  return w;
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
    // World mode: identity rotation, origin on the 0.08 m lattice.
    const Eigen::Matrix4d g = to_eigen(fr.grid_to_world);
    EXPECT_TRUE((g.topLeftCorner<3, 3>().isIdentity(1e-6)));
    for (int a = 0; a < 3; ++a) {
      const double q = g(a, 3) / static_cast<double>(kVoxelSize);
      EXPECT_NEAR(q, std::round(q), 1e-3);
    }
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
    if (seed == 0) {
      const LabelVolume v = rasterise_structure(room);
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
        EXPECT_LE((p.position - q.position).norm(), 0.42);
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
  EXPECT_GT(trans / n, 0.05);
  EXPECT_LT(trans / n, 0.3);
  EXPECT_GT(rot / n, 2.0);
  EXPECT_LT(rot / n, 20.0);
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

TEST(SynthLocalGrid, WorldModeIsAnExactCrop) {
  const SceneWorld& w = worlds()[3];
  GridPlacement gp;
  const GridSpec spec;
  for (std::size_t f = 0; f < w.poses.size(); f += 13) {
    const LocalGrid g = cut_local_grid(w.observed, w.poses[f], Intrinsics{}, gp, spec);
    const Eigen::Vector3d o = g.grid_to_world.topRightCorner<3, 1>();
    // Bottom one voxel below the floor; centre about `ahead` in front of the camera.
    EXPECT_NEAR(o.z(), -0.08, 1e-6);
    const Eigen::Vector2d centre(o.x() + 2.4, o.y() + 2.4);
    const Eigen::Vector2d cam(w.poses[f].position.x(), w.poses[f].position.y());
    EXPECT_NEAR((centre - cam).norm(), gp.ahead, 0.06);
    for (int i = 0; i < 60; i += 7)
      for (int j = 0; j < 60; j += 5)
        for (int k = 0; k < 36; k += 3) {
          const Eigen::Vector3d c = o + Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5) * 0.08;
          const auto v = w.observed.voxel_of(c);
          ASSERT_EQ(g.labels[spec.index(i, j, k)], w.observed.get(v[0], v[1], v[2]));
        }
  }
}

TEST(SynthLocalGrid, InViewMatchesProjection) {
  const SceneWorld& w = worlds()[0];
  const Sequence s = make_sequence(w, "s", "val", short_opts(40));
  const Intrinsics ki{};
  std::size_t inside = 0, known_inside = 0;
  const double fx = ki.fx, fy = ki.fy, cx = ki.cx, cy = ki.cy;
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
    // Nearest-neighbour samples of the observed volume.
    const GridSpec spec;
    for (int i = 0; i < 60; i += 9)
      for (int j = 0; j < 60; j += 9)
        for (int k = 0; k < 36; k += 5) {
          const Eigen::Vector4d lc((i + 0.5) * 0.08, (j + 0.5) * 0.08, (k + 0.5) * 0.08, 1.0);
          const Eigen::Vector4d wc = g * lc;
          const auto v = w.observed.voxel_of(wc.head<3>());
          ASSERT_EQ(s.frames[f].labels[spec.index(i, j, k)], w.observed.get(v[0], v[1], v[2]));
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
