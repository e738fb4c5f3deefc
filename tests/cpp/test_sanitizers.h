// Whether this test binary is built with a sanitizer that owns malloc (ASan, TSan), under gcc
// (__SANITIZE_*__) or clang (__has_feature): tests that replace the allocator or that scale their
// work to the build read OCCWM_TEST_ASAN / OCCWM_TEST_TSAN from here.
#pragma once

#if defined(__SANITIZE_ADDRESS__)
#define OCCWM_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define OCCWM_TEST_ASAN 1
#endif
#endif

#if defined(__SANITIZE_THREAD__)
#define OCCWM_TEST_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define OCCWM_TEST_TSAN 1
#endif
#endif
