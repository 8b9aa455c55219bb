#include "drivesim/config/rig.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "drivesim/config/reader.hpp"

namespace drivesim::config {

bool valid_instance_name(const std::string& name) {
  if (name.empty() || name.size() > 32) return false;
  for (char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-';
    if (!ok) return false;
  }
  return true;
}

ThreadSpec load_thread(const std::filesystem::path& file, const std::string& thread_name) {
  const Document doc = Document::load(file);
  TableReader root(doc);
  TableReader threads = root.table("thread");
  ThreadSpec out;
  bool found = false;
  for (const std::string& name : threads.keys()) {
    TableReader t = threads.table(name);
    ThreadSpec spec;
    spec.name = name;
    spec.priority = static_cast<int>(t.integer("priority", 1, 99, "SCHED_FIFO priority"));
    spec.period_ns = t.integer("period_us", 100, 100000, "µs") * 1000;
    spec.cpu = static_cast<int>(t.integer("cpu", -1, 1023, "CPU index, -1 = any", -1));
    spec.stack_bytes =
        static_cast<std::size_t>(t.integer("stack_kb", 64, 65536, "KiB", 1024)) * 1024;
    t.finish();
    if (name == thread_name) {
      out = spec;
      found = true;
    }
  }
  threads.finish();
  root.finish();
  if (!found) {
    throw ConfigError(file.string() + ": no [thread." + thread_name + "] table (the thread table " +
                      "must describe every real-time thread)");
  }
  return out;
}

namespace {
std::string short_number(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}
}  // namespace

std::optional<SpecViolation> check_control_loading(const ControlLoadingSpec& c) {
  const auto bad = [](std::string key, std::string rule,
                      std::optional<std::size_t> i = std::nullopt) {
    return std::optional<SpecViolation>(SpecViolation{std::move(key), i, std::move(rule)});
  };
  const std::size_t n = c.speed_mps.size();
  if (n < 1 || n > ControlLoadingSpec::kMaxBreakpoints) {
    return bad("speed_mps", "needs 1 … " + std::to_string(ControlLoadingSpec::kMaxBreakpoints) +
                                " speed breakpoints, has " + std::to_string(n));
  }
  for (std::size_t i = 0; i < n; ++i) {
    const double v = c.speed_mps[i];
    if (!std::isfinite(v) || v < 0.0) return bad("speed_mps", "must be finite and ≥ 0 m/s", i);
    if (i > 0 && !(v > c.speed_mps[i - 1])) {
      return bad("speed_mps",
                 "breakpoints must be strictly increasing (" + short_number(v) + " m/s after " +
                     short_number(c.speed_mps[i - 1]) + " m/s)",
                 i);
    }
  }
  const struct {
    const char* key;
    const std::vector<double>* v;
    const char* unit;
  } tables[] = {{"friction_nm", &c.friction_nm, "N·m"},
                {"damping_nms_per_rad", &c.damping_nms_per_rad, "N·m·s/rad"},
                {"centring_nm_per_rad", &c.centring_nm_per_rad, "N·m/rad"}};
  for (const auto& t : tables) {
    if (t.v->size() != n) {
      return bad(t.key, "has " + std::to_string(t.v->size()) + " values but speed_mps has " +
                            std::to_string(n) + " breakpoints (one value per breakpoint)");
    }
    for (std::size_t i = 0; i < n; ++i) {
      const double v = (*t.v)[i];
      // Negative friction, damping or centring would feed energy into the wheel.
      if (!std::isfinite(v) || v < 0.0) {
        return bad(t.key,
                   std::string("must be finite and ≥ 0 ") + t.unit +
                       " (a negative value pushes the wheel instead of resisting it)",
                   i);
      }
    }
  }
  const auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(c.friction_smoothing_radps))
    return bad("friction_smoothing_radps", "must be > 0 rad/s");
  if (!std::isfinite(c.tyre_torque_gain) || c.tyre_torque_gain < 0.0)
    return bad("tyre_torque_gain", "must be finite and ≥ 0 (a negative gain pushes off centre)");
  if (!positive(c.max_torque_nm)) return bad("max_torque_nm", "must be > 0 N·m");
  if (!positive(c.slew_nm_per_s)) return bad("slew_nm_per_s", "must be > 0 N·m/s");
  if (!positive(c.fault_ramp_nm_per_s)) return bad("fault_ramp_nm_per_s", "must be > 0 N·m/s");
  if (c.fault_ramp_nm_per_s > c.slew_nm_per_s) {
    return bad("fault_ramp_nm_per_s", "must not exceed slew_nm_per_s (" +
                                          short_number(c.slew_nm_per_s) +
                                          " N·m/s): the ramp to zero is the gentle one");
  }
  return std::nullopt;
}

ControlLoadingSpec read_control_loading(TableReader& t) {
  ControlLoadingSpec c;
  constexpr std::size_t kMax = ControlLoadingSpec::kMaxBreakpoints;
  if (t.has("speed_mps")) {
    // New breakpoints need their own tables: the defaults belong to the default breakpoints.
    c.speed_mps = t.numbers("speed_mps", {0.0, 150.0}, "m/s", 1, kMax);
    c.friction_nm = t.numbers("friction_nm", {0.0, 20.0}, "N·m", 1, kMax);
    c.damping_nms_per_rad = t.numbers("damping_nms_per_rad", {0.0, 10.0}, "N·m·s/rad", 1, kMax);
    c.centring_nm_per_rad = t.numbers("centring_nm_per_rad", {0.0, 100.0}, "N·m/rad", 1, kMax);
  } else {
    for (const char* k : {"friction_nm", "damping_nms_per_rad", "centring_nm_per_rad"}) {
      if (t.has(k)) t.fail(k, "needs speed_mps (its speed breakpoints) in the same table");
    }
  }
  c.friction_smoothing_radps =
      t.number("friction_smoothing_radps", {0.0, 10.0}, "rad/s", c.friction_smoothing_radps);
  c.tyre_torque_gain = t.number("tyre_torque_gain", {0.0, 10.0}, "-", c.tyre_torque_gain);
  c.max_torque_nm = t.number("max_torque_nm", {0.0, 50.0}, "N·m", c.max_torque_nm);
  c.slew_nm_per_s = t.number("slew_nm_per_s", {0.0, 100000.0}, "N·m/s", c.slew_nm_per_s);
  c.fault_ramp_nm_per_s =
      t.number("fault_ramp_nm_per_s", {0.0, 100000.0}, "N·m/s", c.fault_ramp_nm_per_s);
  if (const auto v = check_control_loading(c)) {
    if (v->index) t.fail_element(v->key, *v->index, v->rule);
    t.fail(v->key, v->rule);
  }
  t.finish();
  return c;
}

std::string vehicle_model_of(const std::filesystem::path& file, std::string* name) {
  const Document doc = Document::load(file);
  TableReader root(doc);
  TableReader v = root.table("vehicle");
  if (name) *name = v.string("name");
  return v.choice("model", {"single_track", "lumped16", "multibody14"});
}

vehicle::SingleTrackParams load_vehicle(const std::filesystem::path& file, std::string* name) {
  const Document doc = Document::load(file);
  TableReader root(doc);
  TableReader v = root.table("vehicle");
  const std::string n = v.string("name");
  if (name) *name = n;
  v.choice("model", {"single_track"});
  v.finish();

  vehicle::SingleTrackParams p;
  TableReader st = root.table("single_track");
  p.mass_kg = st.number("mass_kg", {100, 60000}, "kg");
  p.yaw_inertia_kgm2 = st.number("yaw_inertia_kgm2", {10, 1e6}, "kg·m²");
  p.cg_to_front_m = st.number("cg_to_front_axle_m", {0.1, 10}, "m");
  p.cg_to_rear_m = st.number("cg_to_rear_axle_m", {0.1, 10}, "m");
  p.front_cornering_stiffness_npr =
      st.number("front_cornering_stiffness_n_per_rad", {1000, 5e6}, "N/rad");
  p.rear_cornering_stiffness_npr =
      st.number("rear_cornering_stiffness_n_per_rad", {1000, 5e6}, "N/rad");
  p.steering_ratio = st.number("steering_ratio", {1, 50}, "-");
  p.max_road_wheel_angle_rad =
      st.number("max_road_wheel_angle_deg", {1, 60}, "deg", 35.0) * M_PI / 180.0;
  p.max_drive_force_n = st.number("max_drive_force_n", {0, 1e6}, "N");
  p.max_drive_power_w = st.number("max_drive_power_w", {0, 5e6}, "W");
  p.max_brake_force_n = st.number("max_brake_force_n", {0, 1e6}, "N");
  p.drag_area_m2 = st.number("drag_area_m2", {0, 50}, "m²");
  p.air_density_kgpm3 = st.number("air_density_kg_per_m3", {0.5, 1.5}, "kg/m³", 1.2);
  p.rolling_resistance = st.number("rolling_resistance", {0, 0.1}, "-");
  p.cg_height_m = st.number("cg_height_m", {0.1, 5}, "m");
  p.kinematic_below_mps = st.number("kinematic_below_mps", {0.1, 10}, "m/s", 1.0);
  p.dynamic_above_mps = st.number("dynamic_above_mps", {0.2, 20}, "m/s", 3.0);
  if (p.dynamic_above_mps <= p.kinematic_below_mps) {
    st.fail("dynamic_above_mps", "must be greater than kinematic_below_mps (" +
                                     std::to_string(p.kinematic_below_mps) + " m/s)");
  }
  p.integrator = vehicle::parse_integrator(
                     st.choice("integrator", {"euler", "heun", "ab2", "ab3", "ab4", "rk4"}, "rk4"))
                     .value();
  st.finish();
  root.finish();
  return p;
}

RigConfig load_rig(const std::filesystem::path& rig_file) {
  RigConfig c;
  c.file = rig_file;
  const Document doc = Document::load(rig_file);
  TableReader root(doc);

  TableReader rig = root.table("rig");
  c.name = rig.string("name");
  c.instance = rig.string("instance", "default");
  if (!valid_instance_name(c.instance)) {
    rig.fail("instance", "'" + c.instance + "' must be 1–32 characters of A–Z a–z 0–9 _ -");
  }
  c.threads_file = rig.path("threads");
  c.vehicle_file = rig.path("vehicle");
  c.scenario_file = rig.path("scenario", {});
  rig.finish();

  if (auto rt = root.optional_table("rt")) {
    c.rt.require_rt = rt->boolean("require_rt", false);
    c.rt.lock_memory = rt->boolean("lock_memory", true);
    c.rt.heap_prefault_bytes =
        static_cast<std::size_t>(rt->integer("heap_prefault_mb", 0, 4096, "MiB", 64)) << 20;
    c.rt.stack_prefault_bytes =
        static_cast<std::size_t>(rt->integer("stack_prefault_kb", 0, 65536, "KiB", 256)) << 10;
    c.rt.cpu_dma_latency = rt->boolean("cpu_dma_latency", true);
    rt->finish();
  }
  if (auto io = root.optional_table("io")) {
    c.io.input_timeout_ns =
        io->integer("driver_input_timeout_ms", 1, 10000, "ms", 50) * 1000000;
    c.io.safe_brake = io->number("safe_brake", {0, 1}, "pedal fraction", 0.3);
    io->finish();
  }
  if (auto mo = root.optional_table("motion")) {
    c.platform_file = mo->path("platform", {});
    c.rig_through_daq = mo->choice("rig", {"simulated", "daq"}, "simulated") == "daq";
    c.feedback_timeout_ns = mo->integer("feedback_timeout_ms", 1, 1000, "ms", 5) * 1000000;
    mo->finish();
  }
  if (auto cl = root.optional_table("control_loading"))
    c.control_loading = read_control_loading(*cl);
  root.finish();

  c.core_thread = load_thread(c.threads_file, "core");
  if (c.core_thread.stack_bytes < c.rt.stack_prefault_bytes + (64u << 10)) {
    throw ConfigError(c.threads_file.string() + ": key 'thread.core.stack_kb': " +
                      std::to_string(c.core_thread.stack_bytes / 1024) +
                      " KiB must exceed rt.stack_prefault_kb in " + rig_file.string() + " (" +
                      std::to_string(c.rt.stack_prefault_bytes / 1024) + " KiB) by at least 64 KiB");
  }
  c.vehicle_model = vehicle_model_of(c.vehicle_file, &c.vehicle_name);
  if (c.vehicle_model == "single_track") c.vehicle = load_vehicle(c.vehicle_file, &c.vehicle_name);
  return c;
}

std::filesystem::path find_shipped_file(const std::filesystem::path& rel) {
  namespace fs = std::filesystem;
  if (fs::exists(rel)) return rel;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path beside = exe.parent_path().parent_path().parent_path() / rel;
    if (fs::exists(beside)) return beside;
    const fs::path installed = exe.parent_path().parent_path() / "share/drivesim" / rel;
    if (fs::exists(installed)) return installed;
  }
  return rel;
}

std::filesystem::path default_rig_path() {
  if (const char* env = std::getenv("DRIVESIM_CONFIG"); env && *env) return env;
  return find_shipped_file("config/rig.toml");
}

}  // namespace drivesim::config
