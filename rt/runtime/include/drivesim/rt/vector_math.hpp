#pragma once
// Two arguments at once in one SSE2 register: atan, sin and cos from glibc's vector
// maths library (libmvec, the x86-64 vector function ABI's 2-lane SSE variants _ZGVbN2v_*), for
// about the cost of one scalar libm call. Lane by lane: a lane's result does not depend on the
// other lane. Used by the Magic Formula kernel and the steering's Ackermann angles (rt-safe,
// header only; a user links `mvec m`).
//
// Accuracy: libmvec documents at most 4 ulp. The users' tests measure each function against
// libm over the domain it is used on and assert the bound stated there
// (tests/rt/vehicle/wheel/tire_test.cpp, tests/rt/vehicle/powertrain/steering_test.cpp).

#include <cmath>

#if defined(__SSE2__) && defined(__GLIBC__)
#include <emmintrin.h>
extern "C" {
__m128d _ZGVbN2v_atan(__m128d);
__m128d _ZGVbN2v_sin(__m128d);
__m128d _ZGVbN2v_cos(__m128d);
}
#define DRIVESIM_LIBMVEC_PAIRS 1
#endif

namespace drivesim::rt {

using Double2 = double __attribute__((vector_size(16)));

#if DRIVESIM_LIBMVEC_PAIRS
#define DRIVESIM_PAIR(name, sym)                               \
  inline Double2 name(Double2 x) noexcept {                    \
    return static_cast<Double2>(sym(static_cast<__m128d>(x))); \
  }
#else
// Without SSE2 or glibc (not a target today): libm per lane.
#define DRIVESIM_PAIR(name, sym) \
  inline Double2 name(Double2 x) noexcept { return Double2{sym(x[0]), sym(x[1])}; }
#endif

#if DRIVESIM_LIBMVEC_PAIRS
DRIVESIM_PAIR(atan_pair, _ZGVbN2v_atan)
DRIVESIM_PAIR(sin_pair, _ZGVbN2v_sin)
DRIVESIM_PAIR(cos_pair, _ZGVbN2v_cos)
#else
DRIVESIM_PAIR(atan_pair, std::atan)
DRIVESIM_PAIR(sin_pair, std::sin)
DRIVESIM_PAIR(cos_pair, std::cos)
#endif
#undef DRIVESIM_PAIR

}  // namespace drivesim::rt
