#pragma once
// atan and sin/cos of two arguments at once in one SSE2 register (GCC/Clang vector type, SSE2
// intrinsics), for the Magic Formula kernel (rt/vehicle/wheel/src/mf_kernel.hpp; an internal
// detail, rt-safe): each MF evaluation needs ten arctangents and four sines/cosines that come in
// independent pairs, and one packed pair costs ~70 instructions where two libm atan calls cost
// ~110 with the call overhead.
//
// Accuracy: |atan_pair(x) - atan(x)| <= 2 ulp of atan(x) for every double x, tested over the
// whole range against std::atan (tests/rt/vehicle/wheel/tire_test.cpp,
// MagicFormula.PackedArctangentIsWithinTwoUlpEverywhere). NaN gives NaN, ±inf gives ±pi/2,
// the function is exactly odd. Branch-free, so both lanes take the same path
// (deterministic, no data-dependent timing).
//
// Method (Cody & Waite style): with a = |x|, reduce to |t| <= tan(pi/8):
//   a <= tan(pi/8):            atan(a) = atan(t),        t = a
//   tan(pi/8) < a <= tan(3pi/8): atan(a) = pi/4 + atan(t), t = (a - 1)/(a + 1)
//   a > tan(3pi/8):            atan(a) = pi/2 + atan(t), t = -1/a
// and atan(t) = t + t·s·R(s), s = t², R a degree-10 polynomial interpolating
// (atan(√s)/√s − 1)/s at 11 Chebyshev nodes of [0, tan²(pi/8)] (coefficients computed in
// 60-digit decimal arithmetic; interpolation error < 1e-17 relative).

#include <cmath>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace drivesim::vehicle::detail {

using Double2 = double __attribute__((vector_size(16)));

#if defined(__SSE2__)
// SSE2 intrinsics rather than the generic vector operators: GCC 12 turns the generic lane
// selects into scalar cmov sequences (twice the instructions).
inline Double2 atan_pair(Double2 xv) noexcept {
  const __m128d x = static_cast<__m128d>(xv);
  const __m128d sign_bit = _mm_set1_pd(-0.0);
  const __m128d sign = _mm_and_pd(x, sign_bit);
  const __m128d a = _mm_andnot_pd(sign_bit, x);
  const __m128d one = _mm_set1_pd(1.0);
  const __m128d big = _mm_cmpgt_pd(a, _mm_set1_pd(2.414213562373095));  // tan(3pi/8)
  const __m128d mid = _mm_andnot_pd(big, _mm_cmpgt_pd(a, _mm_set1_pd(0.41421356237309503)));
  const __m128d small = _mm_or_pd(big, mid);  // lanes reduced (the complement is direct)
  // num = big ? -1 : mid ? a - 1 : a;  den = big ? a : mid ? a + 1 : 1.
  const __m128d num =
      _mm_or_pd(_mm_and_pd(big, _mm_sub_pd(_mm_setzero_pd(), one)),
                _mm_or_pd(_mm_and_pd(mid, _mm_sub_pd(a, one)), _mm_andnot_pd(small, a)));
  const __m128d den = _mm_or_pd(_mm_and_pd(big, a), _mm_or_pd(_mm_and_pd(mid, _mm_add_pd(a, one)),
                                                              _mm_andnot_pd(small, one)));
  const __m128d t = _mm_div_pd(num, den);
  const __m128d s = _mm_mul_pd(t, t);
  __m128d r = _mm_add_pd(_mm_mul_pd(s, _mm_set1_pd(-0.01917688711906226)),
                         _mm_set1_pd(0.03923165829558719));
  r = _mm_add_pd(_mm_mul_pd(r, s), _mm_set1_pd(-0.0508544973794026));
  r = _mm_add_pd(_mm_mul_pd(r, s), _mm_set1_pd(0.0585814891280221));
  r = _mm_add_pd(_mm_mul_pd(r, s), _mm_set1_pd(-0.06664511447381948));
  r = _mm_add_pd(_mm_mul_pd(r, s), _mm_set1_pd(0.07692183190826087));
  r = _mm_add_pd(_mm_mul_pd(r, s), _mm_set1_pd(-0.09090904578123903));
  r = _mm_add_pd(_mm_mul_pd(r, s), _mm_set1_pd(0.11111111015256361));
  r = _mm_add_pd(_mm_mul_pd(r, s), _mm_set1_pd(-0.14285714284666542));
  r = _mm_add_pd(_mm_mul_pd(r, s), _mm_set1_pd(0.1999999999999552));
  r = _mm_add_pd(_mm_mul_pd(r, s), _mm_set1_pd(-0.3333333333333333));
  // pi/4 and pi/2 as hi + lo so that the offset adds no rounding error of its own.
  const __m128d base_hi = _mm_or_pd(_mm_and_pd(big, _mm_set1_pd(1.5707963267948966)),
                                    _mm_and_pd(mid, _mm_set1_pd(0.7853981633974483)));
  const __m128d base_lo = _mm_or_pd(_mm_and_pd(big, _mm_set1_pd(6.123233995736766e-17)),
                                    _mm_and_pd(mid, _mm_set1_pd(3.061616997868383e-17)));
  const __m128d y =
      _mm_add_pd(base_hi, _mm_add_pd(t, _mm_add_pd(_mm_mul_pd(t, _mm_mul_pd(s, r)), base_lo)));
  return static_cast<Double2>(_mm_or_pd(y, sign));
}

// sin of two arguments with |x| <= 3pi/2 (the MF's C·atan(phi) with C <= 3, the tyre file's
// limit): |x| > pi/2 folds to pi − |x| (exact by Sterbenz, pi as hi + lo), then
// sin(y) = y + y·s·S(s), s = y², S a degree-7 polynomial interpolating (sin(√s)/√s − 1)/s at 8
// Chebyshev nodes of [0, (pi/2)²]. Within 2 ulp of std::sin on that domain (tested).
inline Double2 sin_pair(Double2 xv) noexcept {
  const __m128d x = static_cast<__m128d>(xv);
  const __m128d sign_bit = _mm_set1_pd(-0.0);
  const __m128d sign = _mm_and_pd(x, sign_bit);
  const __m128d a = _mm_andnot_pd(sign_bit, x);
  const __m128d fold = _mm_cmpgt_pd(a, _mm_set1_pd(1.5707963267948966));
  const __m128d folded = _mm_add_pd(_mm_sub_pd(_mm_set1_pd(3.141592653589793), a),
                                    _mm_set1_pd(1.2246467991473532e-16));
  const __m128d y = _mm_or_pd(_mm_and_pd(fold, folded), _mm_andnot_pd(fold, a));
  const __m128d s = _mm_mul_pd(y, y);
  __m128d r = _mm_add_pd(_mm_mul_pd(s, _mm_set1_pd(2.7314447669863995e-15)),
                         _mm_set1_pd(-7.643970296798572e-13));
  r = _mm_add_pd(_mm_mul_pd(r, s), _mm_set1_pd(1.6058977312464087e-10));
  r = _mm_add_pd(_mm_mul_pd(r, s), _mm_set1_pd(-2.5052107616996182e-08));
  r = _mm_add_pd(_mm_mul_pd(r, s), _mm_set1_pd(2.7557319219163234e-06));
  r = _mm_add_pd(_mm_mul_pd(r, s), _mm_set1_pd(-0.00019841269841254974));
  r = _mm_add_pd(_mm_mul_pd(r, s), _mm_set1_pd(0.008333333333333316));
  r = _mm_add_pd(_mm_mul_pd(r, s), _mm_set1_pd(-0.16666666666666666));
  const __m128d v = _mm_add_pd(y, _mm_mul_pd(y, _mm_mul_pd(s, r)));
  return static_cast<Double2>(_mm_xor_pd(v, sign));
}

// cos of two arguments in [0, pi/2] as sin(pi/2 − x) (the subtraction is exact near pi/2, where
// cos is small, so the relative accuracy holds there too). Within 2 ulp of std::cos (tested).
inline Double2 cos_pair_first_quadrant(Double2 x) noexcept {
  return sin_pair((1.5707963267948966 - x) + 6.123233995736766e-17);
}
#else
// Without SSE2 (not a target today): libm per lane.
inline Double2 atan_pair(Double2 x) noexcept { return Double2{std::atan(x[0]), std::atan(x[1])}; }
inline Double2 sin_pair(Double2 x) noexcept { return Double2{std::sin(x[0]), std::sin(x[1])}; }
inline Double2 cos_pair_first_quadrant(Double2 x) noexcept {
  return Double2{std::cos(x[0]), std::cos(x[1])};
}
#endif

}  // namespace drivesim::vehicle::detail
