// The step path allocates nothing: this binary replaces the global operator new/delete (and,
// outside the sanitizers, malloc & co.) with counting versions and runs every step call,
// error paths included, with 2 OpenMP threads after a warm-up.
#include <gtest/gtest.h>

// The replacements below pair operator new with std::free on purpose.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

#include <atomic>
#include <cstdlib>
#include <new>

#include "test_geo_model.h"
#include "test_session_util.h"

namespace {

std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};

inline void note() {
  if (g_counting.load(std::memory_order_relaxed)) {
    g_allocations.fetch_add(1);
    if (std::getenv("OCCWM_ALLOC_ABORT")) std::abort();  // debugging: find the caller in gdb
  }
}

}  // namespace

#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
#define OCCWM_COUNT_MALLOC 1
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
void __libc_free(void*);
void* malloc(size_t n) {
  note();
  return __libc_malloc(n);
}
void* calloc(size_t n, size_t m) {
  note();
  return __libc_calloc(n, m);
}
void* realloc(void* p, size_t n) {
  note();
  return __libc_realloc(p, n);
}
void* memalign(size_t a, size_t n) {
  note();
  return __libc_memalign(a, n);
}
void* aligned_alloc(size_t a, size_t n) {
  note();
  return __libc_memalign(a, n);
}
int posix_memalign(void** out, size_t a, size_t n) {
  note();
  *out = __libc_memalign(a, n);
  return *out ? 0 : 12;
}
void free(void* p) { __libc_free(p); }
}
#endif

void* operator new(std::size_t n) {
  note();
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void* operator new(std::size_t n, std::align_val_t a) {
  note();
  const size_t al = static_cast<size_t>(a);
  if (void* p = std::aligned_alloc(al, (n + al - 1) / al * al)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n, std::align_val_t a) { return operator new(n, a); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  note();
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  note();
  return std::malloc(n ? n : 1);
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

namespace occwm::testing {
namespace {

class Counting {
 public:
  Counting() {
    g_allocations = 0;
    g_counting = true;
  }
  ~Counting() { g_counting = false; }
  long count() const { return g_allocations.load(); }
};

TEST(NoAllocation, CounterSeesAllocations) {
  long n = 0;
  {
    Counting c;
    auto* v = new std::vector<int>(100);
    n = c.count();
    delete v;
  }
  EXPECT_GE(n, 1);
}

TEST(NoAllocation, StepsAllocateNothing) {
  for (const char* variant : {"roboocc", "occworld"}) {
    const auto m = small_model(variant);
    Session s(m, {2, 0});
    const auto labels = stream_labels(0);
    const auto labels1 = stream_labels(1);
    const auto bad_labels = [&] {
      auto l = labels;
      l[77] = 13;
      return l;
    }();
    const std::vector<FramePose> future = {stream_pose(2), stream_pose(3), stream_pose(4)};
    Forecast f(*m, 3);
    Forecast one(*m, 1);
    std::vector<std::int32_t> tokens(m->token_count());
    std::vector<std::uint8_t> decoded(m->voxel_count());
    std::vector<std::uint8_t> short_labels(100);
    std::vector<float> class_logits(static_cast<size_t>(m->voxel_count()) * m->num_classes());
    FramePose broken = stream_pose(1);
    broken.cam_to_world[0] = 2.0;
    auto steps = [&] {
      EXPECT_TRUE(s.observe(labels, stream_pose(0)));
      EXPECT_TRUE(s.observe(labels1, stream_pose(1)));
      EXPECT_TRUE(s.predict(stream_pose(2), one.buffers()));
      EXPECT_TRUE(s.observe_tokens(s.last_tokens(), stream_pose(2)));
      EXPECT_TRUE(s.rollout(future, f.buffers()));
      EXPECT_TRUE(s.encode(labels, tokens));
      EXPECT_TRUE(s.decode(tokens, decoded, {}, class_logits));
      EXPECT_FALSE(s.observe(bad_labels, stream_pose(3)));
      EXPECT_FALSE(s.observe(labels, broken));
      EXPECT_FALSE(s.predict(stream_pose(3), ForecastBuffers{short_labels, {}, {}, {}}));
      s.reset();
      EXPECT_FALSE(s.predict(stream_pose(3), one.buffers()));
    };
    steps();  // warm-up (OpenMP thread team, first-touch pages)
    long n = 0;
    {
      Counting c;
      steps();
      n = c.count();
    }
    EXPECT_EQ(n, 0) << variant << ": heap allocations on the step path";
  }
}

TEST(NoAllocation, GeometryHeadStepsAllocateNothing) {
  for (int kind : {0, 1, 2}) {  // one-frame head, with token input, a 3-frame history head
    GeoWeights o = kind == 2 ? history_head(3) : GeoWeights{};
    o.token_input = kind == 1;
    const bool token_input = o.token_input;
    const auto m = geo_model(o);
    Session s(m, {2, 0});
    const auto labels = stream_labels(0);
    const auto labels1 = stream_labels(1);
    const std::vector<FramePose> future = {stream_pose(2), stream_pose(3), stream_pose(4)};
    Forecast f(*m, 3);
    Forecast one(*m, 1);
    auto steps = [&] {
      EXPECT_TRUE(s.observe(labels, stream_pose(0)));
      EXPECT_TRUE(s.observe(labels1, stream_pose(1)));
      EXPECT_TRUE(s.predict(stream_pose(2), one.buffers()));
      EXPECT_TRUE(s.observe_forecast(one.tokens, one.labels, stream_pose(2)));
      EXPECT_TRUE(s.observe_tokens(s.last_tokens(), stream_pose(3)));
      EXPECT_TRUE(s.rollout(future, f.buffers()));
      s.reset();
    };
    steps();
    long n = 0;
    {
      Counting c;
      steps();
      n = c.count();
    }
    EXPECT_EQ(n, 0) << "head kind " << kind << " (token_input " << token_input
                    << "): heap allocations on the step path";
  }
}

}  // namespace
}  // namespace occwm::testing
