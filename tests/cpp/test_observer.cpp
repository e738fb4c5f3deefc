// Tests of the benchmark's observers (tools/synth observer.h): what each frame's own perception
// gives beside the ground truth, deterministic per seed, and the observation channel on disk.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <numbers>

#include <Eigen/Geometry>

#include "occwm/classes.h"
#include "occwm/eval/stats.h"
#include "occwm/geometry_eigen.h"
#include "occwm/metrics.h"
#include "occwm/sequence.h"
#include "occwm/synth/dataset.h"
#include "occwm/synth/generator.h"
#include "occwm/synth/rng.h"

namespace occwm::synth {
namespace {

SynthOptions opts_for(ObserverKind kind, bool drift, int frames = 6) {
  SynthOptions o;
  o.frames = frames;
  o.rays_x = 160;
  o.rays_y = 120;
  o.observer.kind = kind;
  o.observer.drift = drift;
  return o;
}

Sequence scene(const SynthOptions& o, std::uint64_t seed = 21) {
  return generate_scene(seed, "scene", "val", o, RoomType::Living);
}

TEST(Observer, GroundTruthObserverWritesNoChannelAndTheSameBytes) {
  const SynthOptions plain = opts_for(ObserverKind::Gt, false);
  SynthOptions other = plain;
  other.observer.mono.error_scale = 2.0;  // ignored by gt
  const Sequence a = scene(plain);
  const Sequence b = scene(other);
  EXPECT_EQ(encode_sequence(a), encode_sequence(b));
  for (const Frame& f : a.frames) EXPECT_FALSE(has_observation(f));
  EXPECT_EQ(a.source.find("observer"), std::string::npos);
}

TEST(Observer, ViewKnowsOnlyItsOwnRaysAndAgreesWithTheTruthThere) {
  const Sequence v = scene(opts_for(ObserverKind::View, false));
  const Sequence g = scene(opts_for(ObserverKind::Gt, false));
  ASSERT_EQ(v.frames.size(), g.frames.size());
  std::size_t own = 0, truth_known = 0, same = 0, occupied = 0;
  for (std::size_t t = 0; t < v.frames.size(); ++t) {
    const Frame& f = v.frames[t];
    EXPECT_EQ(f.labels, g.frames[t].labels) << "the ground truth must not change";
    ASSERT_EQ(f.observed.size(), f.labels.size());
    EXPECT_FALSE(f.observed_cam_to_world.has_value());
    for (std::size_t i = 0; i < f.labels.size(); ++i) {
      truth_known += f.labels[i] != kUnknown;
      if (f.observed[i] == kUnknown) continue;
      ++own;
      // Every voxel the frame's own rays reached is known in the union over all frames.
      ASSERT_NE(f.labels[i], kUnknown) << "frame " << t << " voxel " << i;
      same += f.observed[i] == f.labels[i];
      occupied += f.observed[i] != kEmpty;
    }
  }
  EXPECT_GT(own, 0u);
  EXPECT_GT(occupied, 0u);
  EXPECT_LT(own, truth_known) << "a frame's own view knows less than the union of all frames";
  EXPECT_GT(static_cast<double>(same) / static_cast<double>(own), 0.97);
}

TEST(Observer, SameSeedSameBytesForEveryObserver) {
  for (const ObserverKind k : {ObserverKind::View, ObserverKind::Mono}) {
    for (const bool drift : {false, true}) {
      const SynthOptions o = opts_for(k, drift, 4);
      const auto a = encode_sequence(scene(o));
      EXPECT_EQ(a, encode_sequence(scene(o))) << observer_name(k) << " drift " << drift;
      EXPECT_NE(a, encode_sequence(scene(o, 22)));
      const Sequence back = decode_sequence(a);
      EXPECT_TRUE(has_observation(back.frames.back()));
    }
  }
}

TEST(Observer, MonoLabelsEveryVoxelAndErrs) {
  const Sequence m = scene(opts_for(ObserverKind::Mono, false));
  Confusion c;
  for (const Frame& f : m.frames) {
    for (const std::uint8_t v : f.observed) ASSERT_NE(v, kUnknown);
    c.add(f.labels, f.observed);
  }
  const Scores s = score(c);
  EXPECT_GT(s.iou, 0.2);
  EXPECT_LT(s.iou, 0.8) << "the mono observer must be a noisy one";
  // Error scale 0 keeps only the resampling: close to the truth.
  SynthOptions clean = opts_for(ObserverKind::Mono, false);
  clean.observer.mono.error_scale = 0.0;
  Confusion c0;
  for (const Frame& f : scene(clean).frames) c0.add(f.labels, f.observed);
  EXPECT_GT(score(c0).iou, 0.85);
  EXPECT_GT(score(c0).iou, s.iou + 0.2);
}

TEST(Observer, DriftIsARandomWalkOfTheBelievedPoseAndLeavesTheLabels) {
  const SynthOptions o = opts_for(ObserverKind::View, true, 40);
  const Sequence d = scene(o);
  const Sequence v = scene(opts_for(ObserverKind::View, false, 40));
  ASSERT_EQ(d.frames.size(), 40u);
  EXPECT_EQ(d.frames[0].observed_cam_to_world, std::optional<Mat4>(d.frames[0].cam_to_world));
  for (std::size_t t = 0; t < d.frames.size(); ++t) {
    EXPECT_EQ(d.frames[t].observed, v.frames[t].observed) << "drift moves poses, not labels";
    ASSERT_TRUE(d.frames[t].observed_grid_to_world.has_value());
    EXPECT_TRUE(rigid_transform_problem(*d.frames[t].observed_grid_to_world).empty());
    // The believed grid sits where the believed camera puts it: same camera-to-grid transform.
    const Eigen::Matrix4d true_rel =
        rigid_inverse(to_eigen(d.frames[t].cam_to_world)) * to_eigen(d.frames[t].grid_to_world);
    const Eigen::Matrix4d obs_rel = rigid_inverse(to_eigen(*d.frames[t].observed_cam_to_world)) *
                                    to_eigen(*d.frames[t].observed_grid_to_world);
    EXPECT_LT((true_rel - obs_rel).cwiseAbs().maxCoeff(), 1e-4);
  }
  const eval::DatasetStats st = eval::compute_stats(d);
  const double per_frame_t = st.drift_translation_sum_m / static_cast<double>(st.drift_pairs);
  const double per_frame_r = st.drift_rotation_sum_deg / static_cast<double>(st.drift_pairs);
  // Per frame about 1 cm (x, y; z a third) and 0.3 deg yaw: the relative-motion error's mean
  // norm is of that order (the rotation about the camera also moves the frame's translation).
  EXPECT_GT(per_frame_t, 0.005);
  EXPECT_LT(per_frame_t, 0.04);
  EXPECT_GT(per_frame_r, 0.1);
  EXPECT_LT(per_frame_r, 0.6);
  const double over16 = st.drift16_rotation_sum_deg / static_cast<double>(st.drift16_pairs);
  EXPECT_GT(over16, per_frame_r * 1.5) << "the error grows over a window like a random walk";
}

// The people track: walkers with human sizes and speeds, in the ground truth where they are at
// each frame's time, seen by the frame's own rays; the static scene as without people.
TEST(People, WalkersHaveHumanSizesSpeedsAndStayOnFreeFloor) {
  SynthOptions o = opts_for(ObserverKind::Gt, false, 60);
  o.people = true;
  int people = 0;
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    const SceneWorld w = build_world(seed, RoomType::Living, o);
    people += static_cast<int>(w.people.size());
    EXPECT_LE(w.people.size(), 3u);
    for (const Person& p : w.people) {
      EXPECT_GE(p.height, 1.5);
      EXPECT_LE(p.height, 1.9);
      EXPECT_GE(p.shoulder, 0.4);
      EXPECT_LE(p.shoulder, 0.5);
      ASSERT_EQ(p.times.size(), p.points.size());
      for (std::size_t i = 1; i < p.times.size(); ++i) {
        const double dt = p.times[i] - p.times[i - 1];
        ASSERT_GE(dt, 0.0);
        const double d = (p.points[i] - p.points[i - 1]).norm();
        if (dt > 0.0 && d > 0.0) {
          EXPECT_LE(d / dt, 1.4 + 1e-9) << "faster than a walk";
        }
      }
      // Inside the room unless entering or leaving through a door.
      const std::size_t first = p.enters ? 1 : 0, last = p.points.size() - (p.leaves ? 1 : 0);
      for (std::size_t i = first; i < last; ++i) EXPECT_TRUE(w.scene.room.inside(p.points[i]));
    }
    // People do not change the static scene: same trajectory and static volumes.
    SynthOptions still = o;
    still.people = false;
    const SceneWorld s = build_world(seed, RoomType::Living, still);
    EXPECT_EQ(w.observed.labels, s.observed.labels);
    ASSERT_EQ(w.poses.size(), s.poses.size());
    EXPECT_EQ(w.poses.back().position, s.poses.back().position);
  }
  EXPECT_GT(people, 3) << "six rooms of 0-3 people each";
}

TEST(People, GroundTruthHasThemWhereTheyAreAndTheTableGainsPerson) {
  SynthOptions o = opts_for(ObserverKind::View, false, 40);
  o.people = true;
  std::size_t person_gt = 0, person_seen = 0;
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    const SceneWorld w = build_world(seed, RoomType::Office, o);
    const Sequence seq = make_sequence(w, "scene", "val", o);
    ASSERT_EQ(seq.classes.size(), 13u);
    EXPECT_EQ(seq.classes.back().name, "person");
    EXPECT_EQ(class_count(seq), 13);
    for (std::size_t t = 0; t < seq.frames.size(); ++t) {
      const Frame& f = seq.frames[t];
      EXPECT_DOUBLE_EQ(f.time_s, w.poses[t].time_s);
      if (t > 0) {
        EXPECT_GT(f.time_s, seq.frames[t - 1].time_s);
      }
      for (std::size_t v = 0; v < f.labels.size(); ++v) {
        person_gt += f.labels[v] == kPerson;
        person_seen += f.observed[v] == kPerson;
      }
    }
    // Round trip through the format (13 classes, times).
    EXPECT_EQ(decode_sequence(encode_sequence(seq)), seq);
  }
  EXPECT_GT(person_gt, 0u);
  EXPECT_GT(person_seen, 0u);
  EXPECT_LT(person_seen, person_gt) << "a frame sees a person's near surface only";
}

// The mono calibration (EmbodiedOcc's input quality: 42.89 IoU / 31.13 mIoU against the ground
// truth; measured on the whole of mini val, --seed 1: 44.0 / 31.6, docs/synthetic-benchmark.md).
// The whole split takes minutes, so this checks the first 12 frames of each of its 16 val scenes,
// in a band of +-5 instead of +-3. (Release only: the ASan preset leaves Calibration.* out; the
// Observer.* tests run the same code under the sanitizers.)
TEST(Calibration, MonoOnMiniValScenes) {
  SynthOptions o;
  o.frames = 12;
  o.observer.kind = ObserverKind::Mono;
  Confusion c;
  for (const auto& p : plan_split("mini", 1)) {
    if (p.part != "val") continue;
    const Sequence seq = generate_scene(p.seed, p.scene_id, p.part, o, p.type);
    for (const Frame& f : seq.frames) c.add(f.labels, f.observed);
  }
  const Scores s = score(c);
  EXPECT_NEAR(s.iou, 0.43, 0.05);
  EXPECT_NEAR(s.miou, 0.31, 0.05);
}

TEST(Observer, ParseAndDescribe) {
  EXPECT_EQ(parse_observer("view"), ObserverKind::View);
  EXPECT_EQ(parse_observer("mono"), ObserverKind::Mono);
  EXPECT_EQ(parse_observer("gt"), ObserverKind::Gt);
  try {
    (void)parse_observer("lidar");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("gt, view, mono"), std::string::npos);
  }
  ObserverOptions o;
  EXPECT_EQ(describe(o), "");
  o.kind = ObserverKind::Mono;
  o.drift = true;
  const std::string d = describe(o);
  EXPECT_NE(d.find("observer mono"), std::string::npos);
  EXPECT_NE(d.find("odometry drift"), std::string::npos);
}

}  // namespace
}  // namespace occwm::synth
