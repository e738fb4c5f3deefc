// A session's worker threads: the team a stage (encode, decode, world step) runs on.
//
// run(stage) runs stage() on the caller (team thread 0) and threads - 1 workers, each with its
// Team (parallel.h) installed, and returns when all are done. Between stages the workers spin
// for a few microseconds, then sleep on a futex (std::atomic::wait), so an idle session costs
// no CPU and a loaded machine's other processes get the cores. Nothing is allocated after
// construction.
#pragma once

#include <atomic>
#include <thread>
#include <vector>

#include "kernels/parallel.h"

namespace occwm::kernels {

class ThreadPool {
 public:
  explicit ThreadPool(int threads);  // throws std::system_error if a thread cannot start
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  [[nodiscard]] int size() const noexcept { return threads_; }

  template <class Stage>
  void run(Stage& stage) noexcept {
    run_erased(&invoke<Stage>, &stage);
  }

 private:
  template <class Stage>
  static void invoke(void* stage) noexcept {
    (*static_cast<Stage*>(stage))();
  }
  void run_erased(void (*fn)(void*) noexcept, void* ctx) noexcept;
  void worker(int id) noexcept;

  const int threads_;
  TeamBarrier barrier_;
  std::atomic<unsigned> generation_{0};
  std::atomic<bool> stop_{false};
  void (*fn_)(void*) noexcept = nullptr;
  void* ctx_ = nullptr;
  std::vector<std::thread> workers_;
};

}  // namespace occwm::kernels
