// Whole-pipeline batch runs on the shipped rig: the vehicle models against the reference
// manoeuvres (issue 3's validation), the motion chain on every shipped scenario (envelope,
// stroke, tracking) and the supervisor's reaction to injected faults (issue 4). Everything is
// compared against physics or limits, never against a recorded run of the code itself.
#include "drivesim/core/batch.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <numeric>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

using namespace drivesim;
namespace fs = std::filesystem;

namespace {

constexpr double kG = 9.80665;
constexpr double kDeg = 3.14159265358979323846 / 180.0;
const fs::path kSrc = DRIVESIM_SOURCE_DIR;
// The two full chassis models of the shipped sedan.
const char* const kFullModels[] = {"acura_tsx_lumped16.toml", "acura_tsx_multibody14.toml"};

struct BatchRun {
  std::vector<shm::TelemetrySample> s;
  core::CoreModel model;
  core::BatchResult result;
  double neutral_max_error_m = 0;  // at the end: largest |strut − neutral|
};

struct RunSpec {
  std::string scenario;
  std::string vehicle = "acura_tsx_lumped16.toml";
  bool motion = true;
  core::FaultInjection fault{};
  double duration_s = 0;        // 0: the scenario's
  bool overlap_motion = false;  // run_batch's: motion halves on a second thread
  core::SinkThread sink = core::SinkThread::kCaller;
  int slow_sink_every = 0;  // > 0: the sink sleeps 20 ms every so many samples
};

BatchRun run(const RunSpec& spec) {
  const config::RigConfig rig = config::load_rig(kSrc / "config/rig.toml");
  const driver::Scenario sc = driver::load_scenario(kSrc / "config/scenarios" / spec.scenario);
  core::ModelChoices ch;
  ch.vehicle_file = kSrc / "config/vehicles" / spec.vehicle;
  ch.motion = spec.motion;
  BatchRun r;
  r.model = core::build_core_model(rig, &sc, ch);
  r.model.motion_start_parked = true;
  r.model.fault = spec.fault;
  auto seg = std::make_unique<shm::CoreSegment>();
  core::init_core_segment(*seg, r.model.period_ns);
  core::CorePipeline pipe(r.model, *seg);
  std::atomic<bool> stop{false};
  const double duration = spec.duration_s > 0 ? spec.duration_s : sc.duration_s;
  r.s.reserve(static_cast<std::size_t>(duration * 1000) + 1);
  r.result = core::run_batch(
      pipe, *seg, sc, duration, stop,
      [&](const shm::TelemetrySample& t, std::uint64_t gap) {
        EXPECT_EQ(gap, 0u);
        r.s.push_back(t);
        if (spec.slow_sink_every > 0 &&
            r.s.size() % static_cast<std::size_t>(spec.slow_sink_every) == 0)
          std::this_thread::sleep_for(std::chrono::milliseconds(20));
      },
      {}, spec.overlap_motion, spec.sink);
  if (r.model.motion) {
    for (int i = 0; i < 6; ++i)
      r.neutral_max_error_m = std::max(
          r.neutral_max_error_m,
          std::abs(r.s.back().motion.length_meas_m[i] - r.model.motion->neutral_lengths_m[i]));
  }
  return r;
}

double t_of(const shm::TelemetrySample& s) {
  return static_cast<double>(s.state.sim_time_ns) * 1e-9;
}
double speed(const shm::TelemetrySample& s) { return std::hypot(s.state.vx_mps, s.state.vy_mps); }

// ---- Vehicle validation (issue 3) ---------------------------------------------------------------

// ISO 4138 constant radius: steering-wheel angle against lateral acceleration, the slope over
// the ratio, minus the Ackermann angle's own slope (zero at constant radius), is the understeer
// gradient.
TEST(Validation, Iso4138ConstantRadiusUndersteerGradientMatchesTheMeasuredCar) {
  for (const char* vehicle : kFullModels) {
    const BatchRun r = run({"iso4138-steady-state.toml", vehicle, false});
    const double ratio = r.model.vehicle.single_track.steering_ratio;
    std::vector<double> ay, delta;
    for (const auto& s : r.s) {
      const double a = s.state.vx_mps * s.state.yaw_rate_radps;  // steady: v·r
      if (a > 0.1 * kG && a < 0.4 * kG && s.state.throttle > 0) {
        ay.push_back(a);
        delta.push_back(s.state.steering_wheel_angle_rad / ratio);
      }
    }
    ASSERT_GT(ay.size(), 10000u) << "the run never reached 0.1–0.4 g";
    const double n = static_cast<double>(ay.size());
    const double ma = std::accumulate(ay.begin(), ay.end(), 0.0) / n;
    const double md = std::accumulate(delta.begin(), delta.end(), 0.0) / n;
    double sxy = 0, sxx = 0;
    for (std::size_t i = 0; i < ay.size(); ++i) {
      sxy += (ay[i] - ma) * (delta[i] - md);
      sxx += (ay[i] - ma) * (ay[i] - ma);
    }
    const double k_deg_per_g = sxy / sxx * kG / kDeg;
    std::printf(
        "ISO 4138 (%s, virtual driver on R = 100 m): understeer gradient %.2f deg/g "
        "over %.0f samples in 0.1–0.4 g (measured car 3.6)\n",
        vehicle, k_deg_per_g, n);
    EXPECT_NEAR(k_deg_per_g, 3.6, 0.15 * 3.6) << vehicle;
  }
}

// ISO 7401 step steer: yaw-rate response time (to 90 % of steady state from the 50 % steering
// point) and overshoot, reported and checked for plausibility.
TEST(Validation, Iso7401StepSteerYawResponse) {
  for (const char* vehicle :
       {"acura_tsx_lumped16.toml", "acura_tsx_multibody14.toml", "acura_tsx.toml"}) {
    const BatchRun r = run({"iso7401-step-steer.toml", vehicle, false});
    double sw_final = 0;
    for (const auto& s : r.s) sw_final = std::max(sw_final, s.state.steering_wheel_angle_rad);
    double t50 = -1, t90 = -1, peak = 0, steady = 0;
    int steady_n = 0;
    for (const auto& s : r.s) {
      const double t = t_of(s);
      if (t50 < 0 && s.state.steering_wheel_angle_rad >= 0.5 * sw_final) t50 = t;
      if (t > 14.0) {
        steady += s.state.yaw_rate_radps;
        ++steady_n;
      }
    }
    ASSERT_GT(t50, 0);
    ASSERT_GT(steady_n, 0);
    steady /= steady_n;
    for (const auto& s : r.s) {
      const double t = t_of(s);
      if (t < t50) continue;
      if (t90 < 0 && s.state.yaw_rate_radps >= 0.9 * steady) t90 = t;
      peak = std::max(peak, s.state.yaw_rate_radps);
    }
    const double response_s = t90 - t50, overshoot = peak / steady - 1.0;
    std::printf(
        "ISO 7401 (%s): steady yaw rate %.2f deg/s, response time %.3f s, overshoot %.1f %%\n",
        vehicle, steady / kDeg, response_s, 100 * overshoot);
    EXPECT_GT(steady, 0.0);
    EXPECT_GT(response_s, 0.05);  // a car, not a kinematic bicycle
    EXPECT_LT(response_s, 0.6);
    EXPECT_GE(overshoot, 0.0);
    EXPECT_LT(overshoot, 0.5);
  }
}

// ISO 3888-1 with the virtual driver at 80 km/h: the car's body stays inside every gate.
TEST(Validation, Iso3888DoubleLaneChangeStaysInsideTheGates) {
  for (const char* vehicle : kFullModels) {
    const BatchRun r = run({"iso3888-1-double-lane-change.toml", vehicle, false});
    const road::Road& road = *r.model.vehicle.road;
    ASSERT_EQ(road.gates().size(), 3u);
    // The 2007 TSX body: 1.765 m wide, 4.66 m long (the gates are sized for w = 1.8 m).
    const double half_w = 0.5 * 1.765, half_l = 0.5 * 4.66;
    double worst = 1e9, v_entry = 0;
    road::RoadHint hint;
    for (const auto& s : r.s) {
      const road::Projection p = road.project(s.state.x_m, s.state.y_m, hint);
      for (const road::Gate& g : road.gates()) {
        if (p.s_m + half_l < g.s_start_m || p.s_m - half_l > g.s_end_m) continue;
        if (g.name == 'A' && v_entry == 0) v_entry = speed(s);
        // The body's lateral extent in road coordinates, for its heading relative to the road.
        const double dpsi = s.state.yaw_rad - p.heading_rad;
        const double extent = half_w * std::cos(dpsi) + half_l * std::abs(std::sin(dpsi));
        worst = std::min(
            {worst, (g.left_m - (p.offset_m + extent)), ((p.offset_m - extent) - g.right_m)});
      }
    }
    std::printf("ISO 3888-1 (%s): entry %.1f km/h, smallest clearance to a gate limit %.3f m\n",
                vehicle, 3.6 * v_entry, worst);
    EXPECT_GT(v_entry, 75.0 / 3.6) << vehicle;
    EXPECT_GT(worst, 0.0) << vehicle;
  }
}

// 0–100 km/h and 100–0 braking: plausible for a 2.4 l automatic sedan, gear shifts visible.
TEST(Validation, AccelBrakeTimesPlausibleAndGearsShift) {
  for (const char* vehicle : kFullModels) {
    const BatchRun r = run({"accel-brake.toml", vehicle, false});
    double t100 = -1, t_brake = -1, x_brake = 0, x_stop = 0, t_stop = -1, rpm_max = 0;
    int max_gear = 0, shifts = 0, last_gear = r.s.front().state.gear;
    for (const auto& s : r.s) {
      const double t = t_of(s), v = speed(s);
      if (t100 < 0 && v >= 100 / 3.6) t100 = t;
      if (t100 > 0 && t_brake < 0 && s.state.brake > 0.5) {
        t_brake = t;
        x_brake = s.state.distance_m;
      }
      if (t_brake > 0 && t_stop < 0 && v < 0.05) {
        t_stop = t;
        x_stop = s.state.distance_m;
      }
      if (s.state.gear != last_gear) ++shifts;
      last_gear = s.state.gear;
      max_gear = std::max(max_gear, s.state.gear);
      rpm_max = std::max(rpm_max, s.state.engine_speed_radps * 60 / (2 * 3.14159265358979));
    }
    std::printf(
        "accel-brake (%s): 0–100 km/h %.2f s, braking from %.0f km/h: %.1f m in %.2f s, "
        "top gear %d, %d gear changes, engine up to %.0f rpm\n",
        vehicle, t100, 3.6 * speed(r.s[static_cast<std::size_t>(t_brake * 1000)]), x_stop - x_brake,
        t_stop - t_brake, max_gear, shifts, rpm_max);
    ASSERT_GT(t100, 0) << "never reached 100 km/h";
    EXPECT_GT(t100, 6.0);
    EXPECT_LT(t100, 12.0);
    ASSERT_GT(t_stop, 0) << "never stopped";
    EXPECT_GT(x_stop - x_brake, 30.0);
    EXPECT_LT(x_stop - x_brake, 55.0);
    EXPECT_GE(max_gear, 3);
    EXPECT_GE(shifts, 2);
    EXPECT_GT(rpm_max, 4000.0);
  }
}

// Hill hold: once stopped on the 10 % grade with the brake applied, under 1 mm of drift in 10 s.
TEST(Validation, HillHoldDriftsLessThanAMillimetreInTenSeconds) {
  for (const char* vehicle : kFullModels) {
    const BatchRun r = run({"hill-hold.toml", vehicle, false});
    // The first 10 s window in which the car is stopped and braked on the grade.
    std::size_t start = 0;
    bool found = false;
    for (std::size_t i = 0; i + 11000 < r.s.size() && !found; ++i) {
      const auto& s = r.s[i];
      if (speed(s) < 0.01 && s.state.brake > 0.2 && std::abs(s.state.pitch_rad) > 0.05 &&
          t_of(s) > 5) {
        start = i + 1000;  // settled
        found = true;
        for (std::size_t k = start; k <= start + 10000; ++k)
          found = found && r.s[k].state.brake > 0.2;
        ASSERT_TRUE(found) << "the brake was released within 11 s of stopping, at t = " << t_of(s);
      }
    }
    ASSERT_TRUE(found) << "the car never stood braked on the grade";
    const auto& a = r.s[start];
    const auto& b = r.s[start + 10000];
    const double drift = std::hypot(b.state.x_m - a.state.x_m, b.state.y_m - a.state.y_m);
    std::printf("hill hold (%s): from t = %.1f s, pitch %.2f deg, drift %.4f mm in 10 s\n", vehicle,
                t_of(a), a.state.pitch_rad / kDeg, 1e3 * drift);
    EXPECT_LT(drift, 1e-3) << vehicle;
  }
}

// ---- Motion chain (issue 4) ---------------------------------------------------------------------

struct Tracking {
  double rms_m = 0, lag_s = 0;
  double worst_pose_ratio = 0, stroke_margin_m = 1e9;
  std::size_t run_ticks = 0;
};

Tracking tracking(const BatchRun& r) {
  const motion::MotionChainModel& m = *r.model.motion;
  Tracking tr;
  double sq = 0;
  std::size_t n = 0;
  std::vector<double> cmd, meas;
  for (const auto& s : r.s) {
    const shm::MotionState& ms = s.motion;
    for (std::size_t a = 0; a < 6; ++a)
      tr.worst_pose_ratio =
          std::max(tr.worst_pose_ratio, std::abs(ms.pose[a]) / m.washout.envelope.axis[a].position);
    for (int i = 0; i < 6; ++i)
      tr.stroke_margin_m =
          std::min({tr.stroke_margin_m, ms.length_meas_m[i] - m.kinematics.limits.stroke_min_m,
                    m.kinematics.limits.stroke_max_m - ms.length_meas_m[i]});
    if (ms.supervisor_state != static_cast<std::uint8_t>(motion::MotionState::kRun)) continue;
    ++tr.run_ticks;
    for (int i = 0; i < 6; ++i) {
      const double e = ms.length_cmd_m[i] - ms.length_meas_m[i];
      sq += e * e;
      ++n;
    }
    cmd.push_back(ms.length_cmd_m[0]);
    meas.push_back(ms.length_meas_m[0]);
  }
  tr.rms_m = n ? std::sqrt(sq / static_cast<double>(n)) : 0;
  int best = 0;
  double best_err = 1e300;
  for (int lag = 0; lag <= 30 && cmd.size() > 100; ++lag) {
    double e = 0;
    for (std::size_t k = static_cast<std::size_t>(lag); k < cmd.size(); ++k) {
      const double d = meas[k] - cmd[k - static_cast<std::size_t>(lag)];
      e += d * d;
    }
    if (e < best_err) {
      best_err = e;
      best = lag;
    }
  }
  tr.lag_s = best * 1e-3;
  return tr;
}

// Every shipped scenario: the platform stays inside the envelope and every strut inside its
// stroke on every tick, no fault, and the platform follows the washout's command (the seed
// paper's Fig. 7): RMS length error under 1 mm, lag under 10 ms.
TEST(MotionBatch, EveryShippedScenarioStaysInsideTheEnvelopeAndTracks) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(kSrc / "config/scenarios"))
    if (e.path().extension() == ".toml") names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  ASSERT_GE(names.size(), 7u);
  for (const std::string& name : names) {
    // The long steady-state circle adds nothing over its first minute for the platform.
    const double d = name == "iso4138-steady-state.toml" ? 60.0 : 0.0;
    const BatchRun r = run({name, "acura_tsx_lumped16.toml", true, {}, d});
    const Tracking tr = tracking(r);
    std::uint32_t faults = 0;
    for (const auto& s : r.s) faults |= s.motion.latched_fault;
    std::printf(
        "%-36s RUN %5.1f s, rms %.3f mm, lag %2.0f ms, pose ≤ %.2f of Table 1, stroke "
        "margin ≥ %.0f mm\n",
        name.c_str(), static_cast<double>(tr.run_ticks) * 1e-3, 1e3 * tr.rms_m, 1e3 * tr.lag_s,
        tr.worst_pose_ratio, 1e3 * tr.stroke_margin_m);
    EXPECT_EQ(faults, 0u) << name;
    EXPECT_GT(tr.run_ticks, r.s.size() / 2) << name;
    EXPECT_LE(tr.worst_pose_ratio, 1.0 + 1e-9) << name;
    EXPECT_GT(tr.stroke_margin_m, 0.0) << name;
    EXPECT_LT(tr.rms_m, 1e-3) << name;
    EXPECT_LT(tr.lag_s, 0.010) << name;
  }
}

// --fault KIND@T: the supervisor (or, for a stalled core, the DAQ's watchdog) parks the
// platform, the telemetry shows it, and no setpoint ever jumps.
TEST(MotionBatch, InjectedFaultsParkThePlatform) {
  using K = core::FaultInjection::Kind;
  struct Case {
    K kind;
    motion::FaultCause cause;  // kNone: the core's supervisor is not the one that acts
  };
  const Case cases[] = {{K::kNan, motion::FaultCause::kNonFinite},
                        {K::kEstop, motion::FaultCause::kEStop},
                        {K::kFeedbackLoss, motion::FaultCause::kFeedbackLost},
                        {K::kCoreStall, motion::FaultCause::kNone}};
  for (const Case& c : cases) {
    core::FaultInjection f;
    f.kind = c.kind;
    f.time_s = 12.0;  // mid-manoeuvre in the J-turn
    const BatchRun r = run({"j-turn.toml", "acura_tsx_lumped16.toml", true, f, 22.0});
    bool running_before = false;
    double homing_from = -1, worst_rate = 0;
    for (std::size_t k = 1; k < r.s.size(); ++k) {
      const auto& s = r.s[k];
      const double t = t_of(s);
      if (t < f.time_s &&
          s.motion.supervisor_state == static_cast<std::uint8_t>(motion::MotionState::kRun))
        running_before = true;
      if (t >= f.time_s && homing_from < 0 && s.motion.homing) homing_from = t;
      for (int i = 0; i < 6; ++i)
        worst_rate = std::max(
            worst_rate,
            std::abs(s.motion.length_meas_m[i] - r.s[k - 1].motion.length_meas_m[i]) / 1e-3);
    }
    const auto& last = r.s.back().motion;
    std::printf(
        "fault %-13s at %.1f s: homing from %.3f s, final %s, DAQ took over %d, park error "
        "%.3f mm, strut speed ≤ %.2f m/s\n",
        core::to_string(c.kind), f.time_s, homing_from,
        motion::to_string(static_cast<motion::MotionState>(last.supervisor_state)),
        last.daq_engaged, 1e3 * r.neutral_max_error_m, worst_rate);
    EXPECT_TRUE(running_before) << core::to_string(c.kind);
    EXPECT_GE(homing_from, f.time_s) << core::to_string(c.kind);
    EXPECT_LT(homing_from, f.time_s + 0.1) << core::to_string(c.kind);
    EXPECT_EQ(last.homing, 1) << core::to_string(c.kind);
    EXPECT_LT(r.neutral_max_error_m, 1e-3) << core::to_string(c.kind);
    EXPECT_LT(worst_rate, 1.0) << core::to_string(c.kind);
    if (c.kind == K::kCoreStall) {
      EXPECT_EQ(last.daq_engaged, 1);
      EXPECT_TRUE(r.s.back().state.status & shm::kStateStalled);
    } else {
      EXPECT_EQ(last.latched_fault, static_cast<std::uint8_t>(c.cause)) << core::to_string(c.kind);
      EXPECT_EQ(last.supervisor_state, static_cast<std::uint8_t>(motion::MotionState::kParked))
          << core::to_string(c.kind);
    }
  }
}

// Stepped batch runs are deterministic: two runs give the same state and motion, bit for bit.
TEST(MotionBatch, BatchRunsAreDeterministic) {
  const BatchRun a =
      run({"iso3888-1-double-lane-change.toml", "acura_tsx_lumped16.toml", true, {}, 15});
  const BatchRun b =
      run({"iso3888-1-double-lane-change.toml", "acura_tsx_lumped16.toml", true, {}, 15});
  ASSERT_EQ(a.s.size(), b.s.size());
  std::size_t differ = 0;
  for (std::size_t k = 0; k < a.s.size(); ++k) {
    if (std::memcmp(&a.s[k].state, &b.s[k].state, sizeof(shm::VehicleState)) != 0 ||
        std::memcmp(&a.s[k].motion, &b.s[k].motion, sizeof(shm::MotionState)) != 0)
      ++differ;
  }
  EXPECT_EQ(differ, 0u);
}

// The motion halves on a second thread (drivesim offline's default on two cores) give the same
// samples in the same order as the plain ticks, with and without an injected fault — the stall
// and the e-stop are where the two halves' hand-off carries more than the state.
TEST(MotionBatch, OverlappedMotionHalvesGiveTheSameRunBitForBit) {
  const core::FaultInjection none{};
  core::FaultInjection stall{}, estop{};
  stall.kind = core::FaultInjection::Kind::kCoreStall;
  stall.time_s = 6;
  estop.kind = core::FaultInjection::Kind::kEstop;
  estop.time_s = 6;
  for (const core::FaultInjection& f : {none, stall, estop}) {
    RunSpec spec{"iso3888-1-double-lane-change.toml", "acura_tsx_lumped16.toml", true, f, 10};
    const BatchRun a = run(spec);
    spec.overlap_motion = true;
    const BatchRun b = run(spec);
    ASSERT_EQ(a.s.size(), b.s.size()) << core::to_string(f.kind);
    ASSERT_EQ(a.s.size(), 10000u);
    std::size_t differ = 0;
    for (std::size_t k = 0; k < a.s.size(); ++k) {
      if (std::memcmp(&a.s[k].state, &b.s[k].state, sizeof(shm::VehicleState)) != 0 ||
          std::memcmp(&a.s[k].motion, &b.s[k].motion, sizeof(shm::MotionState)) != 0 ||
          std::memcmp(&a.s[k].input, &b.s[k].input, sizeof(shm::DriverInput)) != 0)
        ++differ;
    }
    EXPECT_EQ(differ, 0u) << core::to_string(f.kind);
    // The fault did what it does (so the comparison covered it): parked at the end.
    if (f.kind != core::FaultInjection::Kind::kNone) {
      EXPECT_NE(b.s.back().motion.homing, 0) << core::to_string(f.kind);
    }
  }
}

// The sink on its own thread (drivesim offline's writer) gets the same samples in the same order,
// every one, also when it is far slower than the pipeline (it sleeps: without the loop waiting
// for it, the producer would lap the 8192-sample ring and the sink would see gaps).
TEST(BatchSink, ASinkOnItsOwnThreadGetsEverySampleInOrder) {
  for (bool overlap : {false, true}) {
    RunSpec spec{"iso3888-1-double-lane-change.toml", "acura_tsx_lumped16.toml", true, {}, 10};
    spec.overlap_motion = overlap;
    const BatchRun a = run(spec);
    spec.sink = core::SinkThread::kBackground;
    spec.slow_sink_every = 500;
    const BatchRun b = run(spec);
    ASSERT_EQ(a.s.size(), 10000u);
    ASSERT_EQ(b.s.size(), a.s.size()) << "overlap " << overlap;
    std::size_t differ = 0;
    for (std::size_t k = 0; k < a.s.size(); ++k) {
      if (std::memcmp(&a.s[k].state, &b.s[k].state, sizeof(shm::VehicleState)) != 0 ||
          std::memcmp(&a.s[k].motion, &b.s[k].motion, sizeof(shm::MotionState)) != 0)
        ++differ;
    }
    EXPECT_EQ(differ, 0u) << "overlap " << overlap;
  }
}

// A sink that fails (a full disk) stops the run, and run_batch rethrows its error once the
// threads are joined, on either thread arrangement.
TEST(BatchSink, ASinksErrorStopsTheRunAndIsRethrown) {
  const config::RigConfig rig = config::load_rig(kSrc / "config/rig.toml");
  const driver::Scenario sc =
      driver::load_scenario(kSrc / "config/scenarios/iso3888-1-double-lane-change.toml");
  for (core::SinkThread where : {core::SinkThread::kCaller, core::SinkThread::kBackground}) {
    for (bool overlap : {false, true}) {
      const core::CoreModel model = core::build_core_model(rig, &sc);
      auto seg = std::make_unique<shm::CoreSegment>();
      core::init_core_segment(*seg, model.period_ns);
      core::CorePipeline pipe(model, *seg);
      std::atomic<bool> stop{false};
      std::uint64_t seen = 0;
      try {
        core::run_batch(
            pipe, *seg, sc, 20.0, stop,
            [&](const shm::TelemetrySample&, std::uint64_t) {
              if (++seen == 3000) throw std::runtime_error("telemetry.csv: no space left");
            },
            {}, overlap, where);
        ADD_FAILURE() << "no error";
      } catch (const std::runtime_error& e) {
        EXPECT_STREQ(e.what(), "telemetry.csv: no space left");
      }
      EXPECT_EQ(seen, 3000u);  // nothing after the error
      // The run stopped soon after (the loop runs ahead of the sink by at most the ring).
      EXPECT_LT(seg->status.ticks.load(), 20000u);
    }
  }
}

}  // namespace
