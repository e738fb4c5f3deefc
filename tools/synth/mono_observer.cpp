// The `mono` observer: a monocular semantic scene completion network (observer.h, docs in
// docs/synthetic-benchmark.md "Observers").
#include "occwm/synth/mono_observer.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "occwm/classes.h"
#include "occwm/synth/local_grid.h"
#include "occwm/synth/patch_noise.h"
#include "occwm/synth/rng.h"

namespace occwm::synth {
namespace {

constexpr std::uint8_t kCeiling = 1, kFloor = 2, kWall = 3, kWindow = 4, kChair = 5, kBed = 6,
                       kSofa = 7, kTable = 8, kTvs = 9, kFurniture = 10, kObjects = 11;

bool is_furnishing(std::uint8_t c) { return c >= kChair && c <= kObjects; }
bool occupied(std::uint8_t c) { return c != kEmpty && c != kUnknown; }

// The look-alike class a confused network outputs instead of c (0: none); `pick` in [0, 1)
// chooses among two partners.
std::uint8_t confusion_partner(std::uint8_t c, double pick) {
  switch (c) {
    case kTable:
      return kFurniture;
    case kFurniture:
      return pick < 0.5 ? kTable : kObjects;
    case kSofa:
      return pick < 0.5 ? kChair : kBed;
    case kChair:
      return kSofa;
    case kBed:
      return kSofa;
    case kWindow:
      return kWall;
    case kObjects:
      return kFurniture;
    case kTvs:
      return kFurniture;
    default:
      return 0;
  }
}

// Voxelises a scene volume into the frame's grid (axis-aligned or sampled, as the ground truth).
std::vector<std::uint8_t> cut(const LabelVolume& v, const Eigen::Matrix4d& g2w,
                              const GridSpec& spec) {
  std::vector<std::uint8_t> out(spec.voxel_count(), kUnknown);
  const bool aligned = g2w.topLeftCorner<3, 3>().isIdentity(0.0);
  if (aligned) {
    voxelise_aligned(v, g2w.topRightCorner<3, 1>(), spec, out);
  } else {
    voxelise_sampled(v, g2w, spec, out);
  }
  return out;
}

// Stream seeds of one frame: `scene` fields are fixed in the world (the network errs the same
// way on the same patch of the room in every frame), `frame` ones are redrawn per frame.
struct Seeds {
  std::uint64_t scene_seed, frame_seed, select;
  Seeds(std::uint64_t scene, std::uint64_t frame)
      : scene_seed(derive_seed(scene, "mono-scene", 0)),
        frame_seed(derive_seed(scene, "mono-frame", frame)),
        select(derive_seed(scene, "mono-select", frame)) {}
};

}  // namespace

std::vector<std::uint8_t> mono_observation(std::uint64_t scene_seed, const LabelVolume& world,
                                           const CameraPose& pose, const Intrinsics& k,
                                           const Eigen::Matrix4d& grid_to_world,
                                           const GridSpec& spec, const VisibilityOptions& vo,
                                           const MonoOptions& m, std::uint64_t frame) {
  const Seeds seeds(scene_seed, frame);
  const double s = m.error_scale;
  // 1. In view: the frame's own rays with a noisy depth. Free space up to the noisy depth, the
  //    surface's label where the noisy depth puts it.
  LabelVolume seen(world.dims, world.base, kUnknown, world.voxel);
  std::vector<Eigen::Vector3d> dirs;
  ray_directions(pose, k, vo.rays_x, vo.rays_y, dirs);
  const std::uint64_t depth_seed = derive_seed(seeds.frame_seed, "depth", 0);
  const std::uint64_t pixel_seed = derive_seed(seeds.frame_seed, "pixel", 0);
  const double px_x = static_cast<double>(k.width) / vo.rays_x;
  const double px_y = static_cast<double>(k.height) / vo.rays_y;
  const double share = std::clamp(m.depth_pixel_share, 0.0, 1.0);
  struct Hit {
    Eigen::Vector3d p;
    std::uint8_t label;
  };
  std::vector<Hit> hits;
  hits.reserve(dirs.size());
  for (int v = 0; v < vo.rays_y; ++v) {
    for (int u = 0; u < vo.rays_x; ++u) {
      const Eigen::Vector3d& d = dirs[static_cast<std::size_t>(v) * vo.rays_x + u];
      const RayHit h = first_hit(world, pose.position, d, vo.max_range);
      const double t = h.hit ? h.t + 0.5 * world.voxel : vo.max_range;
      const double z =
          std::sqrt(1.0 - share * share) *
              smooth_normal2(depth_seed, m.depth_cell_px, (u + 0.5) * px_x, (v + 0.5) * px_y) +
          share * node_normal(pixel_seed, u, v);
      const double tn = std::clamp(t * (1.0 + m.depth_rel * s * z), 0.1, vo.max_range);
      mark_free(seen, pose.position, d, tn);
      if (h.hit) hits.push_back({pose.position + d * tn, h.label});
    }
  }
  for (const Hit& h : hits) {
    const auto g = seen.voxel_of(h.p);
    seen.set(g[0], g[1], g[2], h.label);
  }
  const std::vector<std::uint8_t> in_view = cut(seen, grid_to_world, spec);
  // 2. Out of view and behind surfaces: a completion of the true room, displaced, with pieces
  //    missing and smeared.
  const std::vector<std::uint8_t> truth = cut(world, grid_to_world, spec);
  const int nx = spec.dims[0], ny = spec.dims[1], nz = spec.dims[2];
  const double vs = static_cast<double>(spec.voxel_size);
  const Eigen::Matrix3d rg = grid_to_world.topLeftCorner<3, 3>();
  const Eigen::Vector3d tg = grid_to_world.topRightCorner<3, 1>();
  const auto truth_at = [&](int i, int j, int kk) -> std::uint8_t {
    if (i < 0 || j < 0 || kk < 0 || i >= nx || j >= ny || kk >= nz) return kEmpty;
    const std::uint8_t c = truth[spec.index(i, j, kk)];
    return c == kUnknown ? kEmpty : c;
  };
  enum : std::uint64_t {
    kShiftX = 1,
    kShiftY,
    kMiss,
    kSmear,
    kSmall,
    kConfuse,
    kPick,
    kThick,
    kErode,
    kSpurious,
    kTags
  };
  // Stream seeds per field, derived once per frame.
  std::array<PatchField, kTags> sel_field{}, frame_field{}, scene_field{};
  for (std::uint64_t tag = 1; tag < kTags; ++tag) {
    sel_field[tag] = PatchField(derive_seed(seeds.select, "sel", tag), m.patch_m);
    frame_field[tag] = PatchField(derive_seed(seeds.frame_seed, "patch", tag), m.patch_m);
    scene_field[tag] = PatchField(derive_seed(seeds.scene_seed, "patch", tag), m.patch_m);
  }
  // A patch value: the world-fixed field, or in a frame_share of patches the frame's own.
  const auto patch = [&](const Eigen::Vector3d& x, std::uint64_t tag) {
    const bool per_frame = sel_field[tag].at(x.x(), x.y(), x.z()) < m.frame_share;
    return (per_frame ? frame_field[tag] : scene_field[tag]).at(x.x(), x.y(), x.z());
  };
  std::vector<std::uint8_t> out(spec.voxel_count(), kEmpty);
  std::vector<double> far(spec.voxel_count(), 1.0);
  const Eigen::Vector2d cam(pose.position.x(), pose.position.y());
  const int shift_max = static_cast<int>(std::floor(m.shift_vox * s + 0.5));
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j)
      for (int kk = 0; kk < nz; ++kk) {
        const std::size_t idx = spec.index(i, j, kk);
        const Eigen::Vector3d x = rg * (Eigen::Vector3d(i + 0.5, j + 0.5, kk + 0.5) * vs) + tg;
        const double dist = (Eigen::Vector2d(x.x(), x.y()) - cam).norm();
        const double grow = 1.0 + m.far_extra * std::max(0.0, dist - 2.0);
        far[idx] = grow;
        if (in_view[idx] != kUnknown) {
          out[idx] = in_view[idx];
          continue;
        }
        int di = 0, dj = 0;
        if (shift_max > 0) {
          const auto pick = [&](std::uint64_t tag) {
            return static_cast<int>(std::floor(patch(x, tag) * (2 * shift_max + 1))) - shift_max;
          };
          di = pick(kShiftX);
          dj = pick(kShiftY);
        }
        std::uint8_t c = truth_at(i + di, j + dj, kk);
        if (is_furnishing(c) && patch(x, kMiss) < m.miss_object * s * grow) c = kEmpty;
        if (c == kEmpty && patch(x, kSmear) < m.smear * s * grow) {
          // Smeared: a neighbouring piece's class spills over.
          const int nb[6][3] = {{1, 0, 0},  {-1, 0, 0}, {0, 1, 0},
                                {0, -1, 0}, {0, 0, 1},  {0, 0, -1}};
          for (const auto& o : nb) {
            const std::uint8_t q = truth_at(i + di + o[0], j + dj + o[1], kk + o[2]);
            if (is_furnishing(q)) {
              c = q;
              break;
            }
          }
        }
        out[idx] = c;
      }
  // 3. Everywhere: small things missed, look-alike classes confused.
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j)
      for (int kk = 0; kk < nz; ++kk) {
        const std::size_t idx = spec.index(i, j, kk);
        std::uint8_t& c = out[idx];
        if (!occupied(c)) continue;
        const Eigen::Vector3d x = rg * (Eigen::Vector3d(i + 0.5, j + 0.5, kk + 0.5) * vs) + tg;
        if ((c == kObjects || c == kTvs) && patch(x, kSmall) < m.miss_small * s * far[idx]) {
          c = kEmpty;
          continue;
        }
        const std::uint8_t partner = confusion_partner(c, patch(x, kPick));
        if (partner != 0 && patch(x, kConfuse) < m.confuse * s * far[idx]) c = partner;
      }
  // 4. Surfaces thickened, eroded, spurious occupancy beside them (from a copy, so one voxel).
  const std::vector<std::uint8_t> before = out;
  const auto at = [&](int i, int j, int kk) -> std::uint8_t {
    if (i < 0 || j < 0 || kk < 0 || i >= nx || j >= ny || kk >= nz) return kUnknown;
    return before[spec.index(i, j, kk)];
  };
  const int nb[6][3] = {{0, 0, -1}, {0, 0, 1}, {1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}};
  const std::uint64_t spurious_seed = derive_seed(seeds.frame_seed, "spurious", 0);
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j)
      for (int kk = 0; kk < nz; ++kk) {
        const std::size_t idx = spec.index(i, j, kk);
        const std::uint8_t c = before[idx];
        const Eigen::Vector3d x = rg * (Eigen::Vector3d(i + 0.5, j + 0.5, kk + 0.5) * vs) + tg;
        if (c == kEmpty) {
          std::uint8_t q = kEmpty;
          for (const auto& o : nb) {
            const std::uint8_t n = at(i + o[0], j + o[1], kk + o[2]);
            if (occupied(n)) {
              q = n;
              break;
            }
          }
          if (q == kEmpty) continue;
          const bool thick = patch(x, kThick) < m.thicken * s;
          const bool spur = cell_uniform(spurious_seed, i, j, kk) < m.spurious * s * far[idx];
          if (thick || spur) out[idx] = q;
        } else if (occupied(c) && c != kFloor && c != kCeiling) {
          bool beside_free = false;
          for (const auto& o : nb)
            beside_free = beside_free || at(i + o[0], j + o[1], kk + o[2]) == kEmpty;
          if (beside_free && patch(x, kErode) < m.erode * s) out[idx] = kEmpty;
        }
      }
  return out;
}

}  // namespace occwm::synth
