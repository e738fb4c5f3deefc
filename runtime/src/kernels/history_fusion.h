// The fused history of the aligned world model (issue 27; docs/runtime.md "Fused history"):
// each observed frame is integrated once, at observe, into a voxel grid anchored in the world,
// and a forecast samples that grid once at its pose instead of warping every history frame.
//
// The grid: world voxels (the model's voxel size, the lattice through the world origin) on a
// torus of kFusedX x kFusedY x kFusedZ, each with the integer code counts of the frames that
// saw it (codes 0..K-1 the classes, K unknown; a frame adds nothing where it has no voxel).
// Integration resamples a frame at the world voxels' centres with trilinear weights quantised
// to 1/8 voxel per axis (a corner's weight w / 512, the eight summing to 512), so a frame's
// contribution is an integer and removing the frame that leaves the history is exact: the state
// after any sequence of observes equals the integration of the frames held, in any order.
// A forecast's vote at a voxel is the trilinear sample of the counts at its centre / 512: a
// second resampling, where the frame-by-frame vote (aligned_inputs without fusion) warps each
// frame straight into the forecast's grid. The two differ at class boundaries by that blur.
#pragma once

#include <cstddef>
#include <cstdint>

#include "kernels/aligned.h"
#include "kernels/aligned_detail.h"
#include "kernels/geo.h"
#include "kernels/types.h"

namespace occwm::kernels {

inline constexpr int kFusedX = 128, kFusedY = 128, kFusedZ = 64;
inline constexpr int kFusedCodes = 16;        // per world voxel: K classes + unknown, K <= 15
inline constexpr int kFusedWeight = 512;      // one frame's full weight at a voxel
inline constexpr int kFusedWeightSteps = 8;   // per axis: weights in 1/8
inline constexpr std::size_t kFusedEntries =  // uint16 counts
    static_cast<std::size_t>(kFusedX) * kFusedY * kFusedZ * kFusedCodes;
// History lengths whose counts fit a uint16 (64 frames of 512 on one voxel: 32768; a frame
// whose box wraps the torus can land twice, still below 2^16).
inline constexpr int kFusedMaxHistory = 64;

// World voxels [lo, hi) per axis; ok == false for a box beyond +-2^40 voxels (a pose far
// outside any room), which the fused grid does not take.
struct FusedBox {
  long lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
  bool ok = false;
};

// The world voxels whose trilinear neighbourhood touches a grid of shape s, given the map from
// the grid's voxel coordinates to world voxel coordinates (GeoWarp: q = r c + t).
FusedBox fused_box(const GeoWarp& grid_to_world, const AlignedShape& s) noexcept;

// Whether boxes [0, n) together span at most the torus on every axis (then no two world
// voxels they hold share an entry).
bool fused_fits(const FusedBox* boxes, int n) noexcept;

// Adds (remove: subtracts) one frame's counts over the world voxels of `box` (fused_box of the
// frame): labels (s.nx x s.ny x s.nz, the model's classes or s.unknown), world_to_grid the map
// from world voxel coordinates to the frame's voxel coordinates. Deterministic integer sums on
// any thread count. Needs box.ok and s.classes + 1 <= kFusedCodes.
void fused_integrate(std::uint16_t* counts, const std::uint8_t* labels, const AlignedShape& s,
                     const GeoWarp& world_to_grid, const FusedBox& box, bool remove,
                     const Exec& exec) noexcept;

// The forecast's side: the fused counts and the map from its grid's voxel coordinates to world
// voxel coordinates, with the number of frames they hold.
struct FusedVotes {
  const std::uint16_t* counts = nullptr;
  GeoWarp grid_to_world;
  int frames = 0;
};

// acc[k][l] += the sampled counts of code k / 512 at voxel (x, y, z0 + l), l < lanes, for the
// classes and unknown (k <= K), and acc[K + 1][l] += frames - their sum (outside every frame,
// never below 0): the same units as the frame-by-frame sum over the sources (aligned_detail).
void fused_votes(const FusedVotes& f, const AlignedShape& s, int x, int y, int z0, int lanes,
                 double (*acc)[aligned_detail::kLanes]) noexcept;

}  // namespace occwm::kernels
