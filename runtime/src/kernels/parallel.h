// Static partition of [0, count) into one contiguous range per OpenMP thread. Every kernel
// splits its outputs this way, so which thread computes an element never changes its value.
// Work below kMinParallelWork element-operations runs on the calling thread: a parallel region
// costs more than that (and, on oversubscribed cores, a spinning barrier much more).
#pragma once

#include <omp.h>

#include <algorithm>

namespace occwm::kernels {

inline constexpr long kMinParallelWork = 1L << 17;

template <class Body>
void parallel_ranges(int count, int threads, Body&& body, long work = kMinParallelWork) {
  if (threads <= 1 || count <= 1 || work < kMinParallelWork) {
    body(0, count);
    return;
  }
  const int team = std::min(threads, count);
#pragma omp parallel num_threads(team)
  {
    const long id = omp_get_thread_num();
    const long nt = omp_get_num_threads();
    const int b0 = static_cast<int>(count * id / nt);
    const int b1 = static_cast<int>(count * (id + 1) / nt);
    body(b0, b1);
  }
}

}  // namespace occwm::kernels
