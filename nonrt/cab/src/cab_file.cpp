#include "drivesim/cab/cab_file.hpp"

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "drivesim/config/reader.hpp"

namespace drivesim::cab {

PedalLine fit_pedal_line(const std::vector<double>& travel_m, const std::vector<double>& force_n) {
  // Least squares over the points (n ≥ 2, travel strictly increasing: the denominator is > 0).
  const double n = static_cast<double>(travel_m.size());
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < travel_m.size(); ++i) {
    sx += travel_m[i];
    sy += force_n[i];
    sxx += travel_m[i] * travel_m[i];
    sxy += travel_m[i] * force_n[i];
  }
  PedalLine l;
  l.stiffness_n_per_m = (n * sxy - sx * sy) / (n * sxx - sx * sx);
  l.preload_n = (sy - l.stiffness_n_per_m * sx) / n;
  if (l.preload_n < 0.0) {
    // The frame carries no negative force at rest: the best line through the origin instead
    // (the constrained optimum lies on the constraint when the free one breaks it).
    l.preload_n = 0.0;
    l.stiffness_n_per_m = sxx > 0.0 ? sxy / sxx : 0.0;
  }
  for (std::size_t i = 0; i < travel_m.size(); ++i) {
    const double e = std::abs(force_n[i] - (l.preload_n + l.stiffness_n_per_m * travel_m[i]));
    if (e > l.max_error_n) {
      l.max_error_n = e;
      l.worst_point = i;
    }
  }
  return l;
}

namespace {

// [host.pedal_feel.PEDAL] in table form: force over travel, reduced to the frame's linear law.
PedalLine fit_pedal_table(config::TableReader& p) {
  const std::vector<double> x = p.numbers("travel_m", {0.0, 0.5}, "m", 2, 32);
  const std::vector<double> f = p.numbers("force_n", {0.0, 6553.5}, "N", 2, 32);
  if (f.size() != x.size())
    p.fail("force_n", "has " + std::to_string(f.size()) + " values but travel_m has " +
                          std::to_string(x.size()) + " (one force per travel)");
  for (std::size_t i = 1; i < x.size(); ++i) {
    if (!(x[i] > x[i - 1])) p.fail_element("travel_m", i, "must be strictly increasing");
    if (f[i] < f[i - 1])
      p.fail_element("force_n", i,
                     "must not decrease with travel (a pedal that gives way "
                     "under the foot)");
  }
  const double tol = p.number("fit_tolerance_n", {0.0, 1000.0}, "N", 2.0);
  const PedalLine l = fit_pedal_line(x, f);
  char what[256];
  if (l.max_error_n > tol) {
    std::snprintf(what, sizeof what,
                  "the PedalFeel frame carries a linear law; the table's best line F = %.1f N + "
                  "%.0f N/m · x misses this point by %.2f N, more than fit_tolerance_n = %.2f N",
                  l.preload_n, l.stiffness_n_per_m, l.max_error_n, tol);
    p.fail_element("force_n", l.worst_point, what);
  }
  return l;
}

}  // namespace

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
        double preload = 0, stiffness = 0;
        const char* fit_key = "preload_n";
        if (p.has("travel_m") || p.has("force_n")) {
          if (p.has("preload_n") || p.has("stiffness_n_per_m"))
            p.fail(p.has("preload_n") ? "preload_n" : "stiffness_n_per_m",
                   "give either the force law (preload_n, stiffness_n_per_m) or the table "
                   "(travel_m, force_n), not both");
          const PedalLine line = fit_pedal_table(p);
          preload = line.preload_n;
          stiffness = line.stiffness_n_per_m;
          fit_key = "force_n";
        } else {
          preload = p.number("preload_n", {0.0, 6553.5}, "N");
          stiffness = p.number("stiffness_n_per_m", {0.0, 65535.0}, "N/m");
        }
        const double damping = p.number("damping_ns_per_m", {0.0, 6553.5}, "N·s/m");
        const double friction = p.number("friction_n", {0.0, 6553.5}, "N");
        if (!protocol::pedal_feel_from_si(preload, stiffness, damping, friction, out))
          p.fail(fit_key,
                 "does not fit the PedalFeel frame (preload ≤ 6553.5 N, stiffness ≤ "
                 "65535 N/m)");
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
