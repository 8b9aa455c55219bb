#include "drivesim/config/rig.hpp"

#include <cstdlib>

#include <cmath>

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
