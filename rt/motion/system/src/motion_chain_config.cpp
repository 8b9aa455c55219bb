// Configure-time loading of the whole motion chain from one platform file (not rt-safe).
#include <stdexcept>
#include <string>

#include "drivesim/config/reader.hpp"
#include "drivesim/motion/kinematics_config.hpp"
#include "drivesim/motion/motion_chain.hpp"

namespace drivesim::motion {

MotionChainModel load_motion_chain(const std::filesystem::path& platform_file) {
  MotionChainModel m;
  m.washout = load_washout_file(platform_file);
  m.kinematics = load_kinematics_file(platform_file);
  m.actuation = load_actuation_config(platform_file);
  const config::Document doc = config::Document::load(platform_file);
  config::TableReader root(doc);
  config::TableReader p = root.table("payload");
  m.payload.mass_kg = p.number("mass_kg", {1.0, 20000.0}, "kg");
  m.payload.cg_above_platform_m = p.number("cg_above_platform_m", {-2.0, 3.0}, "m");
  const std::vector<double> inertia = p.numbers("inertia_cg_kgm2", {0.1, 1e6}, "kg·m²", 3, 3);
  m.payload.inertia_cg_kgm2 = Eigen::Vector3d(inertia[0], inertia[1], inertia[2]);
  p.finish();
  config::TableReader sl = root.table("strut_limiter");
  m.strut_limiter.margin_m = sl.number("margin_m", {0.0, 0.5}, "m");
  m.strut_limiter.knee_m = sl.number("knee_m", {0.001, 0.5}, "m");
  const double usable = m.kinematics.limits.stroke_max_m - m.kinematics.limits.stroke_min_m -
                        2.0 * m.strut_limiter.margin_m;
  if (!(usable > 2.0 * m.strut_limiter.knee_m))
    sl.fail("knee_m", "two knees must fit in the usable stroke (" + std::to_string(usable) + " m)");
  if (m.strut_limiter.margin_m <= m.actuation.supervisor.limit_margin_m)
    sl.fail("margin_m", "must exceed the supervisor's limit_margin_m (" +
                            std::to_string(m.actuation.supervisor.limit_margin_m) +
                            " m), or the supervisor faults before the limiter acts");
  sl.finish();
  try {
    derive_motion_chain(m);
  } catch (const std::invalid_argument& e) {
    root.table("kinematics").fail("neutral_height_m", e.what());
  }
  return m;
}

}  // namespace drivesim::motion
