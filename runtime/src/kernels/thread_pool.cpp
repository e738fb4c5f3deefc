#include "kernels/thread_pool.h"

namespace occwm::kernels {

ThreadPool::ThreadPool(int threads) : threads_(threads < 1 ? 1 : threads), barrier_(threads_) {
  workers_.reserve(static_cast<size_t>(threads_ - 1));
  for (int id = 1; id < threads_; ++id) workers_.emplace_back([this, id] { worker(id); });
}

ThreadPool::~ThreadPool() {
  stop_.store(true, std::memory_order_release);
  generation_.fetch_add(1, std::memory_order_acq_rel);
  generation_.notify_all();
  for (std::thread& t : workers_) t.join();
}

void ThreadPool::run_erased(void (*fn)(void*) noexcept, void* ctx) noexcept {
  if (threads_ == 1) {
    Team team{0, 1, &barrier_};
    set_current_team(&team);
    fn(ctx);
    set_current_team(nullptr);
    return;
  }
  fn_ = fn;
  ctx_ = ctx;
  generation_.fetch_add(1, std::memory_order_acq_rel);  // publishes fn_ and ctx_
  generation_.notify_all();
  Team team{0, threads_, &barrier_};
  set_current_team(&team);
  fn(ctx);
  barrier_.wait();  // every worker is done with this stage
  set_current_team(nullptr);
}

void ThreadPool::worker(int id) noexcept {
  unsigned seen = 0;  // the generation at construction (a stage may start before this thread)
  for (;;) {
    for (int spin = 0; spin < 256 && generation_.load(std::memory_order_acquire) == seen; ++spin)
      std::this_thread::yield();
    generation_.wait(seen, std::memory_order_acquire);
    seen = generation_.load(std::memory_order_acquire);
    if (stop_.load(std::memory_order_acquire)) return;
    Team team{id, threads_, &barrier_};
    set_current_team(&team);
    fn_(ctx_);
    barrier_.wait();
    set_current_team(nullptr);
  }
}

}  // namespace occwm::kernels
