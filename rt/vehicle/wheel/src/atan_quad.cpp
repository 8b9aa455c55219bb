// atan_quad() and cos_quad() (atan_pair.hpp): glibc's 4-lane AVX2 arctangent and cosine where the
// CPU has AVX2, two SSE2 pair calls elsewhere. Only the small AVX2 wrapper below is compiled for
// AVX2 (a function target attribute), so the rest of the binary runs on any x86-64.

#include "drivesim/vehicle/atan_pair.hpp"

#if defined(__SSE2__) && defined(__GLIBC__) && defined(__x86_64__)
#include <immintrin.h>
extern "C" {
__m256d _ZGVdN4v_atan(__m256d);  // libmvec, the vector ABI's 4-lane AVX2 variants
__m256d _ZGVdN4v_cos(__m256d);
}
#define DRIVESIM_ATAN_QUAD_AVX2 1
#endif

namespace drivesim::vehicle::detail {

#if DRIVESIM_ATAN_QUAD_AVX2
namespace {

__attribute__((target("avx2"))) Double2x2 split(__m256d y) noexcept {
  return {static_cast<Double2>(_mm256_castpd256_pd128(y)),
          static_cast<Double2>(_mm256_extractf128_pd(y, 1))};
}
__attribute__((target("avx2"))) Double2x2 atan_quad_avx2(Double2 a, Double2 b) noexcept {
  return split(_ZGVdN4v_atan(_mm256_set_m128d(static_cast<__m128d>(b), static_cast<__m128d>(a))));
}
__attribute__((target("avx2"))) Double2x2 cos_quad_avx2(Double2 a, Double2 b) noexcept {
  return split(_ZGVdN4v_cos(_mm256_set_m128d(static_cast<__m128d>(b), static_cast<__m128d>(a))));
}

// Evaluated once during static initialisation; until then (and without AVX2: the CPU or the OS
// lacks it, which __builtin_cpu_supports checks) the pair path is taken.
bool detect_avx2() noexcept {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2");
}
const bool kHaveAvx2 = detect_avx2();

}  // namespace

Double2x2 atan_quad(Double2 a, Double2 b) noexcept {
  if (kHaveAvx2) return atan_quad_avx2(a, b);
  return {atan_pair(a), atan_pair(b)};
}
Double2x2 cos_quad(Double2 a, Double2 b) noexcept {
  if (kHaveAvx2) return cos_quad_avx2(a, b);
  return {cos_pair(a), cos_pair(b)};
}
Double2 atan_half_quad(Double2 a) noexcept {
  if (kHaveAvx2) return atan_quad_avx2(a, Double2{0.0, 0.0}).a;
  return atan_pair(a);
}
Double2 cos_half_quad(Double2 a) noexcept {
  if (kHaveAvx2) return cos_quad_avx2(a, Double2{0.0, 0.0}).a;
  return cos_pair(a);
}
bool atan_quad_uses_avx2() noexcept { return kHaveAvx2; }
#else
Double2 atan_half_quad(Double2 a) noexcept { return atan_pair(a); }
Double2 cos_half_quad(Double2 a) noexcept { return cos_pair(a); }
Double2x2 atan_quad(Double2 a, Double2 b) noexcept { return {atan_pair(a), atan_pair(b)}; }
Double2x2 cos_quad(Double2 a, Double2 b) noexcept { return {cos_pair(a), cos_pair(b)}; }
bool atan_quad_uses_avx2() noexcept { return false; }
#endif

}  // namespace drivesim::vehicle::detail
