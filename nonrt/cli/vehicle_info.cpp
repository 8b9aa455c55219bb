// `drivesim vehicle-info --vehicle FILE`: a vehicle file's key figures as JSON, for people and
// for scripts (validation against measured data).

#include <getopt.h>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <string>

#include "commands.hpp"
#include "drivesim/config/reader.hpp"
#include "drivesim/config/rig.hpp"
#include "drivesim/vehicle/lumped16.hpp"
#include "drivesim/vehicle/multibody14.hpp"
#include "drivesim/vehicle/single_track.hpp"
#include "drivesim/vehicle/steering.hpp"
#include "drivesim/vehicle/tire.hpp"

namespace drivesim::cli {

namespace {

constexpr const char* kUsage = R"(usage: drivesim vehicle-info --vehicle FILE

Prints a vehicle file's key figures as JSON: mass_kg, a_m and b_m (CG to front and rear axle),
wheelbase_m, iz_kgm2, track_front_m, track_rear_m, cornering_stiffness_front_Nprad and
cornering_stiffness_rear_Nprad (per axle, at static load), steering_ratio, and
understeer_gradient_radpmps2 predicted by the single-track model built from them (also in
deg/g). FILE is a lumped16 vehicle (config/vehicles/acura_tsx_lumped16.toml: the effective axle
stiffnesses — its tyre at the static corner loads in series with the compliance and roll steer,
with the aligning moments' share, see docs/vehicle/lumped16.md) or a single_track one
(config/vehicles/acura_tsx.toml: stiffnesses as given; no tracks, so those are null), or a
multibody14 one (config/vehicles/acura_tsx_multibody14.toml: tracks from the hard points, the
effective stiffnesses with the suspension's compliance and roll steer, docs/vehicle/multibody14.md).
)";

std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  char b[40];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

}  // namespace

int vehicle_info_main(int argc, char** argv) {
  enum { kVehicle = 256 };
  static const option longopts[] = {{"vehicle", required_argument, nullptr, kVehicle},
                                    {"help", no_argument, nullptr, 'h'},
                                    {nullptr, 0, nullptr, 0}};
  std::string file;
  optind = 1;
  opterr = 0;
  int c;
  while ((c = getopt_long(argc, argv, ":h", longopts, nullptr)) != -1) {
    switch (c) {
      case kVehicle: file = optarg; break;
      case 'h': std::cout << kUsage; return 0;
      case ':': return usage_error("vehicle-info", std::string("option ") + argv[optind - 1] + " needs a value");
      default: return usage_error("vehicle-info", std::string("unknown option ") + argv[optind - 1]);
    }
  }
  if (optind != argc) return usage_error("vehicle-info", std::string("unexpected argument '") + argv[optind] + "'");
  if (file.empty()) return usage_error("vehicle-info", "--vehicle FILE is required");

  try {
    // Which model the file describes decides its reader.
    std::string model;
    {
      const config::Document doc = config::Document::load(file);
      config::TableReader root(doc);
      model = root.table("vehicle").choice("model", {"single_track", "lumped16", "multibody14"});
    }
    std::string name;
    vehicle::SingleTrackParams st;
    double track_f = NAN, track_r = NAN;
    if (model == "lumped16") {
      const vehicle::Lumped16Model m = vehicle::load_lumped16(file);
      st = vehicle::equivalent_single_track(m);
      track_f = m.front.track_m;
      track_r = m.rear.track_m;
      name = file;
    } else if (model == "multibody14") {
      const vehicle::Multibody14Model m = vehicle::load_multibody14(file);
      st = vehicle::equivalent_single_track(m);
      track_f = m.d.track_m[0];
      track_r = m.d.track_m[1];
      name = file;
    } else {
      st = config::load_vehicle(file, &name);
    }
    const double L = st.cg_to_front_m + st.cg_to_rear_m;
    const double K = vehicle::understeer_gradient(st);
    std::cout << "{\n"
              << "  \"file\": \"" << file << "\",\n"
              << "  \"model\": \"" << model << "\",\n"
              << "  \"mass_kg\": " << num(st.mass_kg) << ",\n"
              << "  \"a_m\": " << num(st.cg_to_front_m) << ",\n"
              << "  \"b_m\": " << num(st.cg_to_rear_m) << ",\n"
              << "  \"wheelbase_m\": " << num(L) << ",\n"
              << "  \"iz_kgm2\": " << num(st.yaw_inertia_kgm2) << ",\n"
              << "  \"track_front_m\": " << num(track_f) << ",\n"
              << "  \"track_rear_m\": " << num(track_r) << ",\n"
              << "  \"cornering_stiffness_front_Nprad\": " << num(st.front_cornering_stiffness_npr) << ",\n"
              << "  \"cornering_stiffness_rear_Nprad\": " << num(st.rear_cornering_stiffness_npr) << ",\n"
              << "  \"steering_ratio\": " << num(st.steering_ratio) << ",\n"
              << "  \"understeer_gradient_radpmps2\": " << num(K) << ",\n"
              << "  \"understeer_gradient_deg_per_g\": " << num(K * 9.80665 * 180.0 / M_PI) << "\n"
              << "}\n";
  } catch (const config::ConfigError& e) {
    std::cerr << "drivesim vehicle-info: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "drivesim vehicle-info: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

}  // namespace drivesim::cli
