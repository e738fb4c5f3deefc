#pragma once
// Counts heap allocations: the test binary that links test_alloc_counter.cpp replaces the global
// operator new/delete (and, outside the sanitizers, malloc & co.) with counting versions. While
// an AllocationCounter lives, every allocation in the process (any thread) is counted.

namespace occwm::testing {

class AllocationCounter {
 public:
  AllocationCounter();  // resets the count and starts counting
  ~AllocationCounter();
  AllocationCounter(const AllocationCounter&) = delete;
  AllocationCounter& operator=(const AllocationCounter&) = delete;
  [[nodiscard]] long count() const;
};

}  // namespace occwm::testing
