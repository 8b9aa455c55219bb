#include "drivesim/cab/cab_file.hpp"

#include "drivesim/config/reader.hpp"

namespace drivesim::cab {

CabFile read_cab_file(const config::Document& doc) {
  CabFile f;
  f.path = doc.path();
  config::TableReader root(doc);
  {
    config::TableReader link = root.table("link");
    f.link = serial::read_link_settings(link);
    link.finish();
  }
  {
    config::TableReader cal = root.table("calibration");
    f.calibration = protocol::read_cab_calibration(cal);
  }
  {
    config::TableReader host = root.table("host");
    HostSettings& h = f.host;
    h.torque_rate_hz = host.number("torque_rate_hz", {10.0, 5000.0}, "Hz", 1000.0);
    h.instruments_rate_hz = host.number("instruments_rate_hz", {1.0, 1000.0}, "Hz", 50.0);
    h.status_timeout_ms = host.number("status_timeout_ms", {10.0, 60000.0}, "ms", 500.0);
    config::TableReader t = host.table("torque");
    TorqueLimits& l = h.torque;
    l.gain = t.number("gain", {-10.0, 10.0}, "-", 1.0);
    l.max_nm = t.number("max_nm", {0.0, 30.0}, "N·m");
    l.slew_nm_per_s = t.number("slew_nm_per_s", {0.1, 10000.0}, "N·m/s");
    l.ramp_down_nm_per_s = t.number("ramp_down_nm_per_s", {0.1, 10000.0}, "N·m/s");
    if (l.ramp_down_nm_per_s > l.slew_nm_per_s)
      t.fail("ramp_down_nm_per_s",
             "must not exceed slew_nm_per_s (the safe ramp is the gentle one)");
    l.stale_state_ms = t.number("stale_state_ms", {2.0, 1000.0}, "ms", 20.0);
    t.finish();
    if (auto pf = host.optional_table("pedal_feel")) {
      protocol::PedalFeel feel{};
      const auto pedal = [&](const char* name, protocol::PedalFeelParams& out) {
        config::TableReader p = pf->table(name);
        const double preload = p.number("preload_n", {0.0, 6553.5}, "N");
        const double stiffness = p.number("stiffness_n_per_m", {0.0, 65535.0}, "N/m");
        const double damping = p.number("damping_ns_per_m", {0.0, 6553.5}, "N·s/m");
        const double friction = p.number("friction_n", {0.0, 6553.5}, "N");
        if (!protocol::pedal_feel_from_si(preload, stiffness, damping, friction, out))
          p.fail("preload_n", "does not fit the PedalFeel frame");
        p.finish();
      };
      pedal("accelerator", feel.accelerator);
      pedal("brake", feel.brake);
      pedal("clutch", feel.clutch);
      pf->finish();
      h.pedal_feel = feel;
    }
    host.finish();
  }
  (void)root.optional_table("emulator");  // drivesim-cab-emu's model of the cab
  root.finish();
  return f;
}

CabFile load_cab_file(const std::filesystem::path& file) {
  return read_cab_file(config::Document::load(file));
}

CabFile parse_cab_file(std::string_view text, const std::string& name) {
  return read_cab_file(config::Document::parse(text, name));
}

}  // namespace drivesim::cab
