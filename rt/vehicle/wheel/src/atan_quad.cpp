// The AVX2 side of atan_quad() and cos_quad() (atan_pair.hpp): glibc's 4-lane AVX2 arctangent
// and cosine (whether they run: rt/cpu_features.hpp). Only these small wrappers are
// compiled for AVX2 (a function target attribute), so the rest of the binary runs on any
// x86-64; they are called only when rt::kUseAvx2 is set.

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

}  // namespace

__attribute__((target("avx2"))) Double2x2 atan_quad_avx2(Double2 a, Double2 b) noexcept {
  return split(_ZGVdN4v_atan(_mm256_set_m128d(static_cast<__m128d>(b), static_cast<__m128d>(a))));
}
__attribute__((target("avx2"))) Double2x2 cos_quad_avx2(Double2 a, Double2 b) noexcept {
  return split(_ZGVdN4v_cos(_mm256_set_m128d(static_cast<__m128d>(b), static_cast<__m128d>(a))));
}
#else
// Never called (rt::kUseAvx2 is false without x86-64): the pair path, for completeness.
Double2x2 atan_quad_avx2(Double2 a, Double2 b) noexcept { return {atan_pair(a), atan_pair(b)}; }
Double2x2 cos_quad_avx2(Double2 a, Double2 b) noexcept { return {cos_pair(a), cos_pair(b)}; }
#endif

}  // namespace drivesim::vehicle::detail
