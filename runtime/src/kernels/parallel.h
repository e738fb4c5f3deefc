// Static partition of [0, count) into one contiguous range per OpenMP thread. Every kernel
// splits its outputs this way, so which thread computes an element never changes its value.
#pragma once

#include <omp.h>

#include <algorithm>

namespace occwm::kernels {

template <class Body>
void parallel_ranges(int count, int threads, Body&& body) {
  if (threads <= 1 || count <= 1) {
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
