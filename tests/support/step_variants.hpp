#pragma once
// For the chassis models' tests: a road with a grade change (a vertical curve) and a cross-slope,
// wide enough to leave the reference line, and the check that a step's two compiled variants
// (AVX2 and baseline x86-64, rt/cpu_features.hpp) give the same bits.
#include <gtest/gtest.h>

#include <cmath>

#include "drivesim/road/road.hpp"
#include "drivesim/rt/cpu_features.hpp"

namespace drivesim::test {

inline road::Road sloped_test_road() {
  road::RoadSpec spec;
  spec.start.x_m = -50.0;
  spec.segments.push_back({});
  spec.segments.back().length_m = 2000.0;
  spec.lanes = 16;  // wide: the manoeuvres leave the reference line
  spec.off_road_mu = 1.0;
  spec.grades.push_back({150.0, 0.06, 40.0});
  spec.cross_slope = 0.03;
  return road::Road::build(spec);
}

// From state `a`: 6 s of a limit step steer (2.5 rad at the wheel from 0.2 s) with 40 % throttle
// for 3 s, then 80 % brake, 1 ms steps, each step taken by `step_variant(state, inputs, avx2)`
// with avx2 true and false on two copies; every state element and output the model keeps must be
// equal to the bit, every step. `yaw` reads the state's yaw angle, to check the car turned.
template <class State, class Inputs, class StepVariant, class Yaw>
void expect_variants_give_the_same_bits(State a, Inputs in, StepVariant step_variant, Yaw yaw) {
  if (!rt::cpu_has_avx2()) {
    GTEST_SKIP() << "this CPU has no AVX2: only the baseline variant runs, nothing to compare";
  }
  State b = a;
  constexpr double kDt = 0.001;  // [s]
  for (int i = 0; i < 6000; ++i) {
    const double t = i * kDt;
    in.steering_wheel_angle_rad = t > 0.2 ? 2.5 : 0.0;
    in.throttle = t < 3.0 ? 0.4 : 0.0;
    in.brake = t < 3.0 ? 0.0 : 0.8;
    ASSERT_TRUE(step_variant(a, in, kDt, true)) << "t = " << t;
    ASSERT_TRUE(step_variant(b, in, kDt, false)) << "t = " << t;
    ASSERT_TRUE((a.x.array() == b.x.array()).all()) << "state differs at t = " << t;
    for (std::size_t k = 0; k < a.wheel_load_n.size(); ++k) {
      ASSERT_EQ(a.wheel_load_n[k], b.wheel_load_n[k]) << "t = " << t << ", corner " << k;
      ASSERT_EQ(a.tyre[k].fx_n, b.tyre[k].fx_n) << "t = " << t << ", corner " << k;
      ASSERT_EQ(a.tyre[k].fy_n, b.tyre[k].fy_n) << "t = " << t << ", corner " << k;
      ASSERT_EQ(a.wheel[k].omega_radps, b.wheel[k].omega_radps) << "t = " << t;
    }
    ASSERT_TRUE((a.accel_body_mps2.array() == b.accel_body_mps2.array()).all()) << "t = " << t;
  }
  // The manoeuvre did something: the car turned and braked.
  EXPECT_GT(std::abs(yaw(a)), 0.5);
}

}  // namespace drivesim::test
