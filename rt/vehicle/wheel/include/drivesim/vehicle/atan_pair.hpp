#pragma once
// atan and sin/cos of two arguments at once in one SSE2 register, for the Magic Formula kernel
// (rt/vehicle/wheel/src/mf_kernel.hpp; an internal detail, rt-safe): each MF evaluation needs
// ten arctangents and five sines/cosines that come in independent pairs. glibc's vector math
// library (libmvec, the x86-64 vector function ABI's 2-lane SSE variants _ZGVbN2v_*) evaluates a
// pair in one call for about the cost of one scalar libm call.
//
// Accuracy: libmvec documents at most 4 ulp; tests/rt/vehicle/wheel/tire_test.cpp measures the
// pairs against std::atan / std::sin / std::cos over the domains the kernel uses and asserts
// the bound it states there.

#include <cmath>

#if defined(__SSE2__) && defined(__GLIBC__)
#include <emmintrin.h>
// glibc's libmvec (linked by rt/vehicle/wheel/CMakeLists.txt); the names are the vector ABI's.
extern "C" {
__m128d _ZGVbN2v_atan(__m128d);
__m128d _ZGVbN2v_sin(__m128d);
__m128d _ZGVbN2v_cos(__m128d);
}
#endif

namespace drivesim::vehicle::detail {

using Double2 = double __attribute__((vector_size(16)));

#if defined(__SSE2__) && defined(__GLIBC__)
inline Double2 atan_pair(Double2 x) noexcept {
  return static_cast<Double2>(_ZGVbN2v_atan(static_cast<__m128d>(x)));
}
inline Double2 sin_pair(Double2 x) noexcept {
  return static_cast<Double2>(_ZGVbN2v_sin(static_cast<__m128d>(x)));
}
// cos of two arguments in [-3pi/2, 3pi/2] (the MF's slope and trail, C·atan(phi) with C <= 3).
inline Double2 cos_pair(Double2 x) noexcept {
  return static_cast<Double2>(_ZGVbN2v_cos(static_cast<__m128d>(x)));
}
// cos of two arguments in [0, pi/2] (the MF's weighting functions).
inline Double2 cos_pair_first_quadrant(Double2 x) noexcept { return cos_pair(x); }
#else
// Without SSE2 or glibc (not a target today): libm per lane.
inline Double2 atan_pair(Double2 x) noexcept { return Double2{std::atan(x[0]), std::atan(x[1])}; }
inline Double2 sin_pair(Double2 x) noexcept { return Double2{std::sin(x[0]), std::sin(x[1])}; }
inline Double2 cos_pair(Double2 x) noexcept { return Double2{std::cos(x[0]), std::cos(x[1])}; }
inline Double2 cos_pair_first_quadrant(Double2 x) noexcept { return cos_pair(x); }
#endif

// Four arctangents at once, as two pairs {a, b}: on a CPU with AVX2 one call of libmvec's 4-lane
// variant (_ZGVdN4v_atan, ~0.7 of the cost of a pair call), elsewhere two atan_pair() calls
// (src/atan_quad.cpp decides once at start-up; the binary needs no -march). Both are within
// libmvec's 4 ulp of std::atan (tested); they can differ from each other in the last bit
// (~1 value in 10^4), so the tyre's results can differ in the last bits between CPUs with and
// without AVX2, as glibc's own libm already does with its FMA variants. Same CPU, same bits.
struct Double2x2 {
  Double2 a, b;
};
// src/atan_quad.cpp: whether this CPU takes the AVX2 path (set once during static
// initialisation; false before that, and with DRIVESIM_NO_AVX2=1 in the environment), and the
// out-of-line AVX2 wrappers (only they are compiled for AVX2: a function target attribute).
extern const bool kAtanQuadAvx2;
Double2x2 atan_quad_avx2(Double2 a, Double2 b) noexcept;
Double2x2 cos_quad_avx2(Double2 a, Double2 b) noexcept;

inline Double2x2 atan_quad(Double2 a, Double2 b) noexcept {
  if (kAtanQuadAvx2) return atan_quad_avx2(a, b);
  return {atan_pair(a), atan_pair(b)};
}
// Four cosines likewise (_ZGVdN4v_cos or two cos_pair() calls), |x| <= 3pi/2.
inline Double2x2 cos_quad(Double2 a, Double2 b) noexcept {
  if (kAtanQuadAvx2) return cos_quad_avx2(a, b);
  return {cos_pair(a), cos_pair(b)};
}
// Two lanes with the values atan_quad()/cos_quad() give them (the same bits whichever path), for
// the wheel step's calls with only two arguments, so that they match the full kernel's.
inline Double2 atan_half_quad(Double2 a) noexcept {
  if (kAtanQuadAvx2) return atan_quad_avx2(a, Double2{0.0, 0.0}).a;
  return atan_pair(a);
}
inline Double2 cos_half_quad(Double2 a) noexcept {
  if (kAtanQuadAvx2) return cos_quad_avx2(a, Double2{0.0, 0.0}).a;
  return cos_pair(a);
}
inline bool atan_quad_uses_avx2() noexcept { return kAtanQuadAvx2; }

}  // namespace drivesim::vehicle::detail
