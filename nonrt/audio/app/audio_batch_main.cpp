// drivesim-audio-batch: runs a scenario in virtual time with the lumped 16-DOF vehicle and its
// scenario driver, and writes the telemetry that drivesim-audio renders (engine speed, gear and
// tyre slip, which the core's telemetry does not carry yet). Deterministic; not real time.

#include <getopt.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <numbers>
#include <optional>
#include <string>

#include "drivesim/driver/scenario.hpp"
#include "drivesim/vehicle/lumped16.hpp"
#include "drivesim/version.hpp"

namespace {

namespace fs = std::filesystem;
using namespace drivesim;

constexpr const char* kUsage =
    R"(usage: drivesim-audio-batch --scenario FILE.toml --csv OUT.csv [options]

Runs SCENARIO (config/scenarios/*.toml: road, start, scripted or closed-loop driver) in virtual
time at 1 kHz with the lumped 16-DOF vehicle model (engine, automatic gearbox, Magic Formula
tyres) and writes the columns drivesim-audio reads: t_s, speed_mps, engine_rpm, throttle,
brake, gear, slip_ratio_max, slip_angle_max_rad (max |kappa|, |alpha| over the four tyres).
A stand-in until the real-time core runs a model with a power train and publishes these;
then `drivesim record` output will be rendered directly.

options:
  -s, --scenario FILE   the scenario to run
  -o, --csv FILE        where to write the telemetry
      --vehicle FILE    lumped 16-DOF vehicle file (default:
                        config/vehicles/acura_tsx_lumped16.toml, from the working directory,
                        beside the build, or installed under
                        PREFIX/share/drivesim/)
      --every N         write every Nth 1 ms tick (default: 10, i.e. 100 rows per second)
  -q, --quiet           only errors
  -h, --help            this text
      --version         print the version

exit status: 0 ok, 1 the model failed (non-finite state), 2 bad usage or configuration
)";

[[noreturn]] void usage_error(const std::string& m) {
  std::cerr << "drivesim-audio-batch: " << m << "\n(see drivesim-audio-batch --help)\n";
  std::exit(2);
}

fs::path beside_build(const fs::path& rel) {
  if (fs::exists(rel)) return rel;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path p = exe.parent_path().parent_path().parent_path() / rel;
    if (fs::exists(p)) return p;
    // Installed: PREFIX/bin/drivesim-audio-batch and PREFIX/share/drivesim/config/.
    const fs::path installed = exe.parent_path().parent_path() / "share/drivesim" / rel;
    if (fs::exists(installed)) return installed;
  }
  return rel;
}

}  // namespace

int main(int argc, char** argv) {
  enum { kVehicle = 256, kEvery, kVersion };
  static const option longopts[] = {{"scenario", required_argument, nullptr, 's'},
                                    {"csv", required_argument, nullptr, 'o'},
                                    {"vehicle", required_argument, nullptr, kVehicle},
                                    {"every", required_argument, nullptr, kEvery},
                                    {"quiet", no_argument, nullptr, 'q'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, kVersion},
                                    {nullptr, 0, nullptr, 0}};
  std::optional<fs::path> scenario_file, csv_file, vehicle_file;
  long every = 10;
  bool quiet = false;
  opterr = 0;
  int c;
  while ((c = getopt_long(argc, argv, ":s:o:qh", longopts, nullptr)) != -1) {
    switch (c) {
      case 's':
        scenario_file = optarg;
        break;
      case 'o':
        csv_file = optarg;
        break;
      case kVehicle:
        vehicle_file = optarg;
        break;
      case kEvery: {
        char* end = nullptr;
        every = std::strtol(optarg, &end, 10);
        if (end == optarg || *end || every < 1 || every > 1000)
          usage_error(std::string("--every: '") + optarg + "' is not a whole number 1 .. 1000");
        break;
      }
      case 'q':
        quiet = true;
        break;
      case 'h':
        std::cout << kUsage;
        return 0;
      case kVersion:
        std::cout << "drivesim-audio-batch " << drivesim::kVersion << "\n";
        return 0;
      case ':':
        usage_error(std::string(argv[optind - 1]) + " needs a value");
      default:
        usage_error(std::string("unknown option '") + argv[optind - 1] + "'");
    }
  }
  if (optind < argc) usage_error(std::string("unexpected argument '") + argv[optind] + "'");
  if (!scenario_file) usage_error("--scenario FILE is required");
  if (!csv_file) usage_error("--csv FILE is required");

  driver::Scenario sc;
  vehicle::Lumped16Model model;
  const fs::path vfile =
      vehicle_file ? *vehicle_file : beside_build("config/vehicles/acura_tsx_lumped16.toml");
  try {
    sc = driver::load_scenario(*scenario_file);
    model = vehicle::load_lumped16(vfile);
  } catch (const std::exception& e) {
    std::cerr << "drivesim-audio-batch: " << e.what() << "\n";
    return 2;
  }

  std::FILE* out = std::fopen(csv_file->c_str(), "w");
  if (!out) {
    std::cerr << "drivesim-audio-batch: " << csv_file->string()
              << ": cannot write: " << std::strerror(errno) << "\n";
    return 2;
  }
  std::fputs("t_s,speed_mps,engine_rpm,throttle,brake,gear,slip_ratio_max,slip_angle_max_rad\n",
             out);

  const auto selector = [](shm::GearSelector g) {
    return static_cast<vehicle::Selector>(static_cast<std::uint8_t>(g));
  };
  vehicle::Lumped16State s =
      vehicle::initial_lumped16_state(model, sc.road, sc.start.x_m, sc.start.y_m, sc.start.yaw_rad,
                                      sc.start.speed_mps, selector(sc.start.gear));
  driver::ScenarioDriver drv(sc);
  constexpr double dt = 0.001;  // s
  const auto ticks = static_cast<long>(std::llround(sc.duration_s / dt));
  double max_kappa = 0, max_alpha = 0, max_speed = 0, max_rpm = 0;
  int max_gear = 0;
  for (long k = 0; k <= ticks; ++k) {
    const double t = static_cast<double>(k) * dt;
    driver::VehicleObservation obs;
    obs.x_m = s.x(vehicle::kLX);
    obs.y_m = s.x(vehicle::kLY);
    obs.yaw_rad = s.x(vehicle::kLYaw);
    obs.speed_mps = s.x(vehicle::kLVx);
    obs.yaw_rate_radps = s.x(vehicle::kLR);
    const shm::DriverInput di = drv.sample(t, obs);
    vehicle::Lumped16Inputs in;
    in.steering_wheel_angle_rad = di.steering_wheel_angle_rad;
    in.throttle = di.throttle;
    in.brake = di.brake;
    in.selector = selector(di.gear);
    if (k > 0 && vehicle::step(model, s, in, sc.road, dt) != vehicle::StepStatus::kOk) {
      std::cerr << "drivesim-audio-batch: the vehicle model failed at t = " << t << " s\n";
      std::fclose(out);
      return 1;
    }
    if (k % every != 0) continue;
    double kappa = 0, alpha = 0;
    for (const auto& w : s.tyre) {
      kappa = std::max(kappa, std::abs(w.kappa));
      alpha = std::max(alpha, std::abs(w.alpha_rad));
    }
    const double speed = std::hypot(s.x(vehicle::kLVx), s.x(vehicle::kLVy));
    const double rpm = s.engine_speed_radps * 30.0 / std::numbers::pi;
    std::fprintf(out, "%.3f,%.4f,%.1f,%.4f,%.4f,%d,%.5f,%.5f\n", t, speed, rpm, di.throttle,
                 di.brake, s.gear, kappa, alpha);
    max_kappa = std::max(max_kappa, kappa);
    max_alpha = std::max(max_alpha, alpha);
    max_speed = std::max(max_speed, speed);
    max_rpm = std::max(max_rpm, rpm);
    max_gear = std::max(max_gear, s.gear);
  }
  if (std::fclose(out) != 0) {
    std::cerr << "drivesim-audio-batch: " << csv_file->string() << ": write failed\n";
    return 1;
  }
  if (!quiet) {
    std::printf("scenario      %s (%.1f s, %s driver)\n", sc.name.c_str(), sc.duration_s,
                sc.closed_loop() ? "closed-loop" : "scripted");
    std::printf("vehicle       %s\n", vfile.c_str());
    std::printf("max speed     %.1f m/s, engine %.0f rpm, gear %d\n", max_speed, max_rpm, max_gear);
    std::printf("max slip      |kappa| %.3f, |alpha| %.3f rad\n", max_kappa, max_alpha);
    std::printf("csv           %s (every %ld ms)\n", csv_file->c_str(), every);
  }
  return 0;
}
