#pragma once
// Runs fn(i) for i in [0, n) on OpenMP threads. Exceptions do not cross the parallel region:
// each is kept, work after the lowest failing index is skipped, and the exception of the lowest
// failing index is rethrown afterwards (the same one a serial loop would have thrown).
#include <omp.h>

#include <atomic>
#include <cstddef>
#include <exception>
#include <limits>
#include <vector>

namespace occwm::eval::detail {

template <class Fn>
void parallel_for(std::size_t n, int threads, Fn&& fn) {
  std::vector<std::exception_ptr> errors(n);
  std::atomic<std::size_t> first_failure{std::numeric_limits<std::size_t>::max()};
  const int nt = threads > 0 ? threads : omp_get_max_threads();
  const auto count = static_cast<long long>(n);
#pragma omp parallel for schedule(dynamic, 1) num_threads(nt)
  for (long long ii = 0; ii < count; ++ii) {
    const auto i = static_cast<std::size_t>(ii);
    if (i > first_failure.load()) continue;
    try {
      fn(i);
    } catch (...) {
      errors[i] = std::current_exception();
      std::size_t cur = first_failure.load();
      while (i < cur && !first_failure.compare_exchange_weak(cur, i)) {
      }
    }
  }
  for (auto& e : errors) {
    if (e) std::rethrow_exception(e);
  }
}

}  // namespace occwm::eval::detail
