// Whether this test binary, and so the topos-server and tools built beside it
// in the same build folder, is instrumented by AddressSanitizer or
// ThreadSanitizer (`make asan`, `make tsan`). Their allocators pad every block
// and keep freed memory in quarantine, so a bound on a process's RSS measures
// the sanitizer, not Topos: tests that assert one skip in such a build.
#ifndef TOPOS_TESTS_SUPPORT_SANITIZERS_H_
#define TOPOS_TESTS_SUPPORT_SANITIZERS_H_

namespace topos::testing {

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
inline constexpr bool kSanitizedBuild = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
inline constexpr bool kSanitizedBuild = true;
#else
inline constexpr bool kSanitizedBuild = false;
#endif
#else
inline constexpr bool kSanitizedBuild = false;
#endif

}  // namespace topos::testing

#endif  // TOPOS_TESTS_SUPPORT_SANITIZERS_H_
