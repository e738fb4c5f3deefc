// Threading of the kernels.
//
// A stage of the engine (one tokenizer encode or decode, one world step) runs on a team: the
// session's thread pool (thread_pool.h), threads = SessionParams::threads. Inside it, each
// kernel splits [0, count) of its outputs into one contiguous range per team thread and ends
// with a team barrier; sequential bits in between run on thread 0 (team_serial). The barrier
// spins briefly, then yields the core. (An OpenMP region per kernel, or per stage with
// libgomp's default wait policy, spins for milliseconds whenever another process holds a core:
// docs/runtime.md "Threads".)
//
// Outside a team (a kernel called on its own, e.g. by tests and benchmarks) parallel_ranges
// opens an OpenMP region of `threads`. Either way every output element is computed by exactly
// one thread in a fixed order, so results do not depend on the thread count. Work below
// kMinParallelWork element-operations runs on one thread.
#pragma once

#include <omp.h>

#include <algorithm>
#include <atomic>

namespace occwm::kernels {

// About 5 us of work on one core, against a team barrier's ~1 us. (1 << 17 left the small
// model's LayerNorms, GroupNorm statistics and BatchNorm affines, 900 x 32 values each, on one
// thread: 2 threads ran its predict 6 % and its observe 10 % slower than with this bound.)
inline constexpr long kMinParallelWork = 1L << 14;

// A reusable barrier for a fixed number of threads: spin, then yield.
class TeamBarrier {
 public:
  explicit TeamBarrier(int threads) noexcept : threads_(threads) {}
  void wait() noexcept;

 private:
  const int threads_;
  std::atomic<int> arrived_{0};
  std::atomic<unsigned> phase_{0};
};

struct Team {
  int id = 0, size = 1;
  TeamBarrier* barrier = nullptr;
};

// The team the calling thread works in (nullptr outside run_team).
Team* current_team() noexcept;
void set_current_team(Team* team) noexcept;

// Runs f on thread 0 of the current team (then the team waits), or directly outside a team.
template <class F>
void team_serial(F&& f) noexcept {
  Team* team = current_team();
  if (team == nullptr || team->size == 1) {
    f();
    return;
  }
  if (team->id == 0) f();
  team->barrier->wait();
}

template <class Body>
void parallel_ranges(int count, int threads, Body&& body, long work = kMinParallelWork) {
  if (Team* team = current_team(); team != nullptr) {
    if (team->size == 1) {
      body(0, count);
      return;
    }
    if (count <= 1 || work < kMinParallelWork) {
      if (team->id == 0) body(0, count);
    } else {
      const long id = team->id, nt = team->size;
      body(static_cast<int>(count * id / nt), static_cast<int>(count * (id + 1) / nt));
    }
    team->barrier->wait();
    return;
  }
  if (threads <= 1 || count <= 1 || work < kMinParallelWork) {
    body(0, count);
    return;
  }
  const int team_size = std::min(threads, count);
#pragma omp parallel num_threads(team_size)
  {
    const long id = omp_get_thread_num();
    const long nt = omp_get_num_threads();
    const int b0 = static_cast<int>(count * id / nt);
    const int b1 = static_cast<int>(count * (id + 1) / nt);
    body(b0, b1);
  }
}

}  // namespace occwm::kernels
