#pragma once
// The vehicle model the core runs, whichever chassis model the vehicle file selects: the linear
// single-track reference, or a full model (lumped 16-DOF, multibody 14-DOF) on the scenario's
// road. One interface, so
// the pipeline, the offline runner and the tests do not care which.
//
// Model/data split: VehicleSimModel is built at configure time by load_vehicle_sim() (not
// rt-safe: reads files, may throw config::ConfigError). init() positions the car (configure time
// or a run boundary). step() is rt-safe: no allocation, no I/O, no clock.

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include "drivesim/core/control_loading.hpp"
#include "drivesim/road/road.hpp"
#include "drivesim/shm/messages.hpp"
#include "drivesim/vehicle/lumped16.hpp"
#include "drivesim/vehicle/multibody14.hpp"
#include "drivesim/vehicle/single_track.hpp"

namespace drivesim::core {

enum class ChassisModel : std::uint8_t { kSingleTrack = 0, kLumped16 = 1, kMultibody14 = 2 };
const char* to_string(ChassisModel m) noexcept;

struct VehicleSimModel {
  ChassisModel kind = ChassisModel::kSingleTrack;
  std::string name;
  vehicle::SingleTrackParams single_track;  // kSingleTrack (and the reference for the others)
  std::shared_ptr<const vehicle::Lumped16Model> lumped16;  // kLumped16
  std::shared_ptr<const vehicle::Multibody14Model> multibody14;  // kMultibody14
  // The ground under the tyres (the scenario's; flat by default).
  std::shared_ptr<const road::Road> road = std::make_shared<const road::Road>();
  Eigen::Vector3d head_from_cg_m{-0.45, 0.37, 0.60};  // the driver's head, vehicle frame [m]
  // The steering feel and the torque command's limits (the rig file's [control_loading]).
  ControlLoadingModel control_loading = default_control_loading_model();
};

struct VehicleSimState {
  vehicle::SingleTrackState single_track;
  vehicle::Lumped16State lumped16;
  vehicle::Multibody14State multibody14;
  double distance_m = 0;               // path length [m]
  double speed_mps = 0;                // speed over ground, last valid step [m/s]
  double steering_wheel_angle_rad = 0; // last input, for the steering-wheel rate [rad]
  double steering_rate_radps = 0;      // low-passed steering-wheel rate (friction, damping) [rad/s]
  double rack_torque_nm = 0;           // tyres' torque on the wheel via the rack, + left [N·m]
  double steering_torque_nm = 0;       // the control-loading command for the cab, + left [N·m]
  ControlLoadingState control_loading;
  double road_wheel_angle_rad = 0;     // mean front road-wheel angle [rad]
};

struct VehicleSimInput {
  double steering_wheel_angle_rad = 0;  // positive left [rad]
  double throttle = 0;                  // [0 … 1]
  double brake = 0;                     // [0 … 1]
  shm::GearSelector gear = shm::GearSelector::kDrive;
};

// Loads the vehicle file (its [vehicle] model decides which) over `road` (nullptr: flat ground).
VehicleSimModel load_vehicle_sim(const std::filesystem::path& vehicle_file,
                                 std::shared_ptr<const road::Road> road);

// At rest or rolling at speed_mps on the road at (x, y), heading yaw (not rt-safe for lumped16).
void init(const VehicleSimModel& m, VehicleSimState& s, double x_m, double y_m, double yaw_rad,
          double speed_mps, shm::GearSelector gear);

// One tick (rt-safe): the chassis model, then the control loading (steering_torque_nm). On
// kNonFinite the vehicle's state is unchanged (the caller makes it safe) and the control loading
// counts a non-finite input and ramps its torque towards zero.
vehicle::StepStatus step(const VehicleSimModel& m, VehicleSimState& s, const VehicleSimInput& in,
                         double dt_s) noexcept;

// The state as published (every VehicleState field but tick, time, inputs, status). rt-safe.
void fill_state(const VehicleSimModel& m, const VehicleSimState& s, shm::VehicleState& out) noexcept;

// After a refused step: bring the car to rest where it last was valid (rt-safe).
void make_safe(const VehicleSimModel& m, VehicleSimState& s) noexcept;

}  // namespace drivesim::core
