#pragma once
// tanh and exp of two arguments at once, for the friction of two struts in the simulated rig's
// actuator step (hydraulic_actuator.cpp; an internal detail, rt-safe): glibc's libmvec pairs
// (rt/vector_math.hpp). The friction needs tanh(v/v_s) and exp(−v²/v_st²) of every strut on
// every sub-step while the struts move slowly.
//
// Accuracy: libmvec documents at most 4 ulp; tests/rt/motion/actuation/hydraulic_actuator_test.cpp
// measures both against std::tanh / std::exp over the whole range the friction uses and asserts
// the bound stated there.

#include "drivesim/rt/vector_math.hpp"

namespace drivesim::motion::detail {

using rt::Double2;
using rt::exp_pair;
using rt::tanh_pair;

}  // namespace drivesim::motion::detail
