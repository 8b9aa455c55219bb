#pragma once
// atan and sin/cos of two and four arguments at once, for the Magic Formula kernel
// (rt/vehicle/wheel/src/mf_kernel.hpp; an internal detail, rt-safe): each MF evaluation needs
// eleven arctangents and a few sines/cosines that come in independent pairs. The pairs are
// glibc's libmvec 2-lane functions (rt/vector_math.hpp).
//
// Accuracy: libmvec documents at most 4 ulp; tests/rt/vehicle/wheel/tire_test.cpp measures the
// pairs against std::atan / std::sin / std::cos over the domains the kernel uses and asserts
// the bound it states there.

#include "drivesim/rt/cpu_features.hpp"
#include "drivesim/rt/vector_math.hpp"

#if defined(__SSE2__) && defined(__GLIBC__) && defined(__x86_64__)
#include <immintrin.h>
extern "C" {
__m256d _ZGVdN4v_atan(__m256d);  // libmvec, the vector ABI's 4-lane AVX2 variants
__m256d _ZGVdN4v_cos(__m256d);
}
#define DRIVESIM_ATAN_QUAD_AVX2 1
#endif

namespace drivesim::vehicle::detail {

using rt::atan_pair;
using rt::cos_pair;  // arguments in [-3pi/2, 3pi/2] (the MF's slope and trail, C·atan(phi), C <= 3)
using rt::Double2;
using rt::sin_pair;
// cos of two arguments in [0, pi/2] (the MF's weighting functions).
inline Double2 cos_pair_first_quadrant(Double2 x) noexcept { return cos_pair(x); }

// Four arctangents at once, as two pairs {a, b}: on a CPU with AVX2 one call of libmvec's 4-lane
// variant (_ZGVdN4v_atan, ~0.7 of the cost of a pair call), elsewhere two atan_pair() calls
// (rt::kUseAvx2 decides once at start-up; the binary needs no -march). Both are within
// libmvec's 4 ulp of std::atan (tested); they can differ from each other in the last bit
// (~1 value in 10^4), so the tyre's results can differ in the last bits between CPUs with and
// without AVX2, as glibc's own libm already does with its FMA variants. Same CPU, same bits.
struct Double2x2 {
  Double2 a, b;
};
// The AVX2 wrappers, called only when rt::kUseAvx2 (rt/cpu_features.hpp) is set. Compiled for
// AVX2 (a function target attribute) and inline: a caller compiled for AVX2 as well (the wheel
// step's AVX2 variant, wheel.cpp) gets them without a call; elsewhere the compiler emits one
// out-of-line AVX2 copy and calls it, so the rest of the binary runs on any x86-64.
#if DRIVESIM_ATAN_QUAD_AVX2
__attribute__((target("avx2"))) inline Double2x2 split_quad(__m256d y) noexcept {
  return {static_cast<Double2>(_mm256_castpd256_pd128(y)),
          static_cast<Double2>(_mm256_extractf128_pd(y, 1))};
}
__attribute__((target("avx2"))) inline Double2x2 atan_quad_avx2(Double2 a, Double2 b) noexcept {
  return split_quad(
      _ZGVdN4v_atan(_mm256_set_m128d(static_cast<__m128d>(b), static_cast<__m128d>(a))));
}
__attribute__((target("avx2"))) inline Double2x2 cos_quad_avx2(Double2 a, Double2 b) noexcept {
  return split_quad(
      _ZGVdN4v_cos(_mm256_set_m128d(static_cast<__m128d>(b), static_cast<__m128d>(a))));
}
#else
// Never called (rt::kUseAvx2 is false without x86-64): the pair path, for completeness.
inline Double2x2 atan_quad_avx2(Double2 a, Double2 b) noexcept {
  return {atan_pair(a), atan_pair(b)};
}
inline Double2x2 cos_quad_avx2(Double2 a, Double2 b) noexcept { return {cos_pair(a), cos_pair(b)}; }
#endif

inline Double2x2 atan_quad(Double2 a, Double2 b) noexcept {
  if (rt::kUseAvx2) return atan_quad_avx2(a, b);
  return {atan_pair(a), atan_pair(b)};
}
// Four cosines likewise (_ZGVdN4v_cos or two cos_pair() calls), |x| <= 3pi/2.
inline Double2x2 cos_quad(Double2 a, Double2 b) noexcept {
  if (rt::kUseAvx2) return cos_quad_avx2(a, b);
  return {cos_pair(a), cos_pair(b)};
}
// Two lanes with the values atan_quad()/cos_quad() give them (the same bits whichever path), for
// the wheel step's calls with only two arguments, so that they match the full kernel's.
inline Double2 atan_half_quad(Double2 a) noexcept {
  if (rt::kUseAvx2) return atan_quad_avx2(a, Double2{0.0, 0.0}).a;
  return atan_pair(a);
}
inline Double2 cos_half_quad(Double2 a) noexcept {
  if (rt::kUseAvx2) return cos_quad_avx2(a, Double2{0.0, 0.0}).a;
  return cos_pair(a);
}
inline bool atan_quad_uses_avx2() noexcept { return rt::kUseAvx2; }

}  // namespace drivesim::vehicle::detail
