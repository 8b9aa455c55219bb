#pragma once
// tanh and exp of two arguments at once in one SSE2 register, for the friction of two struts in
// the simulated rig's actuator step (hydraulic_actuator.cpp; an internal detail, rt-safe). The
// friction needs tanh(v/v_s) and exp(−v²/v_st²) of every strut on every sub-step while the
// struts move slowly; glibc's vector maths library (libmvec, the x86-64 vector function ABI's
// 2-lane SSE variants _ZGVbN2v_*) evaluates a pair in one call. Lane by lane: a lane's result
// does not depend on the other lane.
//
// Accuracy: libmvec documents at most 4 ulp; tests/rt/motion/actuation/hydraulic_actuator_test.cpp
// measures both against std::tanh / std::exp over the whole range the friction uses and asserts
// the bound stated there.

#include <cmath>

#if defined(__SSE2__) && defined(__GLIBC__)
#include <emmintrin.h>
// glibc's libmvec (linked by rt/motion/actuation/CMakeLists.txt); the names are the vector ABI's.
extern "C" {
__m128d _ZGVbN2v_tanh(__m128d);
__m128d _ZGVbN2v_exp(__m128d);
}
#endif

namespace drivesim::motion::detail {

using Double2 = double __attribute__((vector_size(16)));

#if defined(__SSE2__) && defined(__GLIBC__)
inline Double2 tanh_pair(Double2 x) noexcept {
  return static_cast<Double2>(_ZGVbN2v_tanh(static_cast<__m128d>(x)));
}
inline Double2 exp_pair(Double2 x) noexcept {
  return static_cast<Double2>(_ZGVbN2v_exp(static_cast<__m128d>(x)));
}
#else
// Without SSE2 or glibc (not a target today): libm per lane.
inline Double2 tanh_pair(Double2 x) noexcept { return Double2{std::tanh(x[0]), std::tanh(x[1])}; }
inline Double2 exp_pair(Double2 x) noexcept { return Double2{std::exp(x[0]), std::exp(x[1])}; }
#endif

}  // namespace drivesim::motion::detail
