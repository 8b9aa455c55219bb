#pragma once
// Which variant of a hot loop runs: the AVX2 one where the CPU (and the OS, which
// __builtin_cpu_supports checks) has AVX2, else the baseline x86-64 (SSE2) one. Only a few
// functions are compiled for AVX2 (a function target attribute, no -march), so the binary runs
// on any x86-64. DRIVESIM_NO_AVX2=1 in the environment forces the SSE2 variants: the bits a CPU
// without AVX2 gives, and how the tests cover those variants on an AVX2 machine. Header only;
// decided once, at static initialisation.
#include <cstdlib>

namespace drivesim::rt {

// Whether this CPU (and OS) can run the AVX2 variants at all.
inline bool cpu_has_avx2() noexcept {
#if defined(__x86_64__) && defined(__GNUC__)
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2");
#else
  return false;
#endif
}

// Whether they run: the CPU has AVX2 and DRIVESIM_NO_AVX2=1 is not set.
inline bool detect_avx2() noexcept {
  const char* off = std::getenv("DRIVESIM_NO_AVX2");
  if (off != nullptr && off[0] == '1') return false;
  return cpu_has_avx2();
}

// The decision, taken once per process.
inline const bool kUseAvx2 = detect_avx2();

}  // namespace drivesim::rt
