// AVX-512 accumulation of the aligned history warp (aligned.h, aligned_detail.h): the trilinear
// code histograms of `count` sources summed for up to eight voxels of one column at a time, one
// voxel per double lane. Defined only on x86-64 with GCC or clang; elsewhere it always returns
// false.
#pragma once

#include <cstdint>

#include "kernels/aligned.h"
#include "kernels/aligned_detail.h"

namespace occwm::kernels::avx512 {

// Voxels (x, y, z0 + l), l < lanes <= kLanes, code-major: acc[k][l] += each source's float
// histogram in double (newest first) and newest[k][l] = the first source's, the caller having
// zeroed both: the values of aligned_detail's add_histogram per voxel, bit for bit (every
// corner's weight in the same order, codes absent from a voxel adding +0). False, touching
// nothing, for a shape it does not take: a grid of 2^31 voxels or more.
bool aligned_votes(const GeoSource* src, int count, const AlignedShape& s, int x, int y, int z0,
                   int lanes, double (*acc)[aligned_detail::kLanes],
                   float (*newest)[aligned_detail::kLanes]) noexcept;

// aligned_detail's finish_voxel for the lanes of one run (voxels z0 .. z0 + lanes - 1 of a
// column; prior and known point at the run's first voxel): the votes, the cell features, the
// class mass in vector lanes, the log prior per lane with std::log, so the same values bit for
// bit. False, touching nothing, for more than 64 codes.
bool aligned_finish_lanes(const double (*acc)[aligned_detail::kLanes],
                          const float (*newest)[aligned_detail::kLanes], int count,
                          const AlignedShape& s, const AlignedPrior& rule, float log_eps, int z0,
                          int lanes, float* feat, float* prior, float* known) noexcept;

// aligned_finish (aligned.h) for the voxels of x rows [x0, x1), the classes of a voxel in the
// lanes: the same values bit for bit (the sums in its order, separate multiplies and adds, the
// gate through std::pow); a fusion without a precomputed output runs its MLP in the same pass
// (each sum in the portable MLP's order). False, touching nothing, for more than 16 classes or,
// with that MLP, more than 16 hidden units.
bool aligned_finish_rows(int x0, int x1, const float* decoded, const float* prior,
                         const float* known, const AlignedShape& s, float prior_scale,
                         float gate_power, const AlignedFusion* fusion, int label_classes,
                         float* logits, std::uint8_t* labels) noexcept;

}  // namespace occwm::kernels::avx512
