// The control loading inside the core's pipeline: an offline (stepped-time) ISO 7401 step steer
// at 80 km/h on every chassis model. The published VehicleState.steering_torque_nm stays inside
// the rig file's torque and slew limits and, in the left turn, pulls the wheel back to the right
// (negative, ISO 8855). Figures are printed, not asserted beyond the limits and signs.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "drivesim/core/batch.hpp"

using namespace drivesim;
namespace fs = std::filesystem;

namespace {

const fs::path kSrc = DRIVESIM_SOURCE_DIR;
constexpr double kDeg = 3.14159265358979323846 / 180.0;

struct Figures {
  double peak_nm = 0;             // max |τ| [N·m]
  double peak_slew_nm_per_s = 0;  // max |Δτ|/Δt [N·m/s]
  double steady_mean_nm = 0;      // mean τ in 13 … 16 s (the held left turn) [N·m]
  double steady_angle_rad = 0;    // mean steering-wheel angle there [rad]
  double straight_mean_nm = 0;    // mean τ in 7 … 9.9 s (straight at 80 km/h) [N·m]
  std::uint64_t samples = 0;
};

Figures step_steer(const std::string& vehicle, const config::ControlLoadingSpec* spec,
                   core::CoreModel* model_out = nullptr) {
  const config::RigConfig rig = config::load_rig(kSrc / "config/rig.toml");
  const driver::Scenario sc =
      driver::load_scenario(kSrc / "config/scenarios/iso7401-step-steer.toml");
  core::ModelChoices ch;
  ch.vehicle_file = kSrc / "config/vehicles" / vehicle;
  ch.motion = false;  // the steering torque does not depend on the platform
  core::CoreModel model = core::build_core_model(rig, &sc, ch);
  if (spec) model.vehicle.control_loading = core::make_control_loading_model(*spec);
  if (model_out) *model_out = model;
  auto seg = std::make_unique<shm::CoreSegment>();
  core::init_core_segment(*seg, model.period_ns);
  core::CorePipeline pipe(model, *seg);
  std::atomic<bool> stop{false};
  Figures f;
  double prev_t = -1, prev_tau = 0;
  double steady_sum = 0, angle_sum = 0, straight_sum = 0;
  int steady_n = 0, straight_n = 0;
  core::run_batch(pipe, *seg, sc, sc.duration_s, stop,
                  [&](const shm::TelemetrySample& s, std::uint64_t) {
                    const double t = static_cast<double>(s.state.sim_time_ns) * 1e-9;
                    const double tau = s.state.steering_torque_nm;
                    EXPECT_TRUE(std::isfinite(tau)) << t;
                    f.peak_nm = std::max(f.peak_nm, std::abs(tau));
                    if (prev_t >= 0 && t > prev_t)
                      f.peak_slew_nm_per_s =
                          std::max(f.peak_slew_nm_per_s, std::abs(tau - prev_tau) / (t - prev_t));
                    if (t >= 13.0) {
                      steady_sum += tau;
                      angle_sum += s.state.steering_wheel_angle_rad;
                      ++steady_n;
                    }
                    if (t >= 7.0 && t < 9.9) {
                      straight_sum += tau;
                      ++straight_n;
                    }
                    prev_t = t;
                    prev_tau = tau;
                    ++f.samples;
                  });
  f.steady_mean_nm = steady_sum / std::max(steady_n, 1);
  f.steady_angle_rad = angle_sum / std::max(steady_n, 1);
  f.straight_mean_nm = straight_sum / std::max(straight_n, 1);
  EXPECT_EQ(pipe.data().vehicle.control_loading.nonfinite_inputs, 0u);
  return f;
}

TEST(ControlLoadingBatch, StepSteerTorqueStaysInsideTheLimitsAndPullsBackToCentre) {
  for (const char* vehicle :
       {"acura_tsx_lumped16.toml", "acura_tsx_multibody14.toml", "acura_tsx.toml"}) {
    core::CoreModel model;
    const Figures f = step_steer(vehicle, nullptr, &model);
    const core::ControlLoadingModel& cl = model.vehicle.control_loading;
    ASSERT_GT(f.samples, 15000u);
    EXPECT_LE(f.peak_nm, cl.max_torque_nm) << vehicle;
    EXPECT_LE(f.peak_slew_nm_per_s, cl.slew_nm_per_s * (1 + 1e-9)) << vehicle;
    EXPECT_NEAR(f.steady_angle_rad, 40 * kDeg, 1 * kDeg) << "the scenario's left step";
    // A wheel held 40° left is pulled back right: negative, and more than the table's centring
    // alone for the full models (their tyres' aligning moment adds to it).
    const double k =
        core::interpolate(cl.speed_mps.data(), cl.centring_nm_per_rad.data(), cl.n, 80.0 / 3.6);
    EXPECT_LT(f.steady_mean_nm, 0.0) << vehicle;
    if (std::string(vehicle) != "acura_tsx.toml") {
      EXPECT_LT(f.steady_mean_nm, -k * f.steady_angle_rad - 0.5) << vehicle;
    } else {
      EXPECT_NEAR(f.steady_mean_nm, -k * f.steady_angle_rad, 0.05) << "single track: table only";
    }
    EXPECT_LT(std::abs(f.straight_mean_nm), 0.2) << vehicle << ": straight ahead, near zero";
    std::printf(
        "%-28s ISO 7401 80 km/h 40°: peak |τ| %.2f N·m (limit %.1f), peak slew %.1f N·m/s "
        "(limit %.0f), held turn %.2f N·m at %.1f° (table centring alone %.2f), "
        "straight %.3f N·m\n",
        vehicle, f.peak_nm, cl.max_torque_nm, f.peak_slew_nm_per_s, cl.slew_nm_per_s,
        f.steady_mean_nm, f.steady_angle_rad / kDeg, -k * f.steady_angle_rad, f.straight_mean_nm);
  }
}

// With a tight limit the published torque is the control loading's: held at the limit, reached
// at the slew rate.
TEST(ControlLoadingBatch, ATightRigLimitBoundsThePublishedTorque) {
  config::ControlLoadingSpec spec;
  spec.max_torque_nm = 1.5;
  spec.slew_nm_per_s = 20.0;
  spec.fault_ramp_nm_per_s = 10.0;
  const Figures f = step_steer("acura_tsx_lumped16.toml", &spec);
  EXPECT_LE(f.peak_nm, 1.5);
  EXPECT_NEAR(f.peak_nm, 1.5, 1e-9) << "the turn needs more than 1.5 N·m, so the clamp holds it";
  EXPECT_LE(f.peak_slew_nm_per_s, 20.0 * (1 + 1e-9));
  EXPECT_NEAR(f.steady_mean_nm, -1.5, 1e-6);
  std::printf(
      "limit 1.5 N·m, slew 20 N·m/s: peak |τ| %.3f N·m, peak slew %.2f N·m/s, held %.3f "
      "N·m\n",
      f.peak_nm, f.peak_slew_nm_per_s, f.steady_mean_nm);
}

}  // namespace

namespace {

// A refused vehicle step (here a non-finite pedal) leaves no valid tyre torque: the published
// torque ramps to zero at the fault ramp, counted, and comes back slewed once the model runs.
TEST(ControlLoadingVehicle, ARefusedVehicleStepRampsTheTorqueDownAndIsCounted) {
  for (const char* vehicle : {"acura_tsx_lumped16.toml", "acura_tsx_multibody14.toml"}) {
    const core::VehicleSimModel m =
        core::load_vehicle_sim(kSrc / "config/vehicles" / vehicle, nullptr);
    core::VehicleSimState s;
    core::init(m, s, 0, 0, 0, 20.0, shm::GearSelector::kDrive);
    core::VehicleSimInput in;
    in.throttle = 0.2;
    in.steering_wheel_angle_rad = 30 * kDeg;
    for (int i = 0; i < 2000; ++i) ASSERT_EQ(core::step(m, s, in, 1e-3), vehicle::StepStatus::kOk);
    const double held = s.steering_torque_nm;
    EXPECT_LT(held, -1.0) << vehicle << ": a left turn pulls back right";
    core::VehicleSimInput bad = in;
    bad.throttle = std::numeric_limits<double>::quiet_NaN();
    const vehicle::StepStatus st = core::step(m, s, bad, 1e-3);
    ASSERT_NE(st, vehicle::StepStatus::kOk) << vehicle << " accepted a NaN throttle";
    EXPECT_EQ(s.control_loading.nonfinite_inputs, 1u);
    EXPECT_NEAR(s.steering_torque_nm - held, m.control_loading.fault_ramp_nm_per_s * 1e-3, 1e-12);
    for (int i = 0; i < 99; ++i) core::step(m, s, bad, 1e-3);
    EXPECT_NEAR(s.steering_torque_nm - held, 100 * m.control_loading.fault_ramp_nm_per_s * 1e-3,
                1e-9);
    EXPECT_EQ(s.control_loading.nonfinite_inputs, 100u);
    std::printf("%s: refused steps ramp %.3f → %.3f N·m in 0.1 s (%.0f N·m/s), counted %llu\n",
                vehicle, held, s.steering_torque_nm, m.control_loading.fault_ramp_nm_per_s,
                static_cast<unsigned long long>(s.control_loading.nonfinite_inputs));
    const double low = s.steering_torque_nm;
    ASSERT_EQ(core::step(m, s, in, 1e-3), vehicle::StepStatus::kOk);
    EXPECT_LE(std::abs(s.steering_torque_nm - low), m.control_loading.slew_nm_per_s * 1e-3 + 1e-12);
  }
}

}  // namespace
