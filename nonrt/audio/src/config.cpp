// config/audio/*.toml → AudioModel (configure time only; not rt-safe).

#include "drivesim/audio/config.hpp"

#include <cstdint>
#include <limits>
#include <string>

namespace drivesim::audio {

namespace {

using config::TableReader;

NoiseBandParams read_band(TableReader t, bool gusts) {
  NoiseBandParams p;
  p.level_dbfs = t.number("level_dbfs", {-120.0, 0.0}, "dBFS");
  p.reference_speed_mps = t.number("reference_speed_mps", {1.0, 100.0}, "m/s");
  p.power_exponent = t.number("power_exponent", {0.5, 8.0}, "-");
  p.centre_hz = t.number("centre_hz", {20.0, 16000.0}, "Hz");
  p.q = t.number("q", {0.2, 20.0}, "-");
  if (gusts) {
    p.gust_depth = t.number("gust_depth", {0.0, 1.0}, "-");
    p.gust_rate_hz = t.number("gust_rate_hz", {0.05, 10.0}, "Hz");
  }
  t.finish();
  return p;
}

}  // namespace

AudioModel read_audio_model(const config::Document& doc) {
  TableReader root(doc);
  AudioModel m;

  TableReader a = root.table("audio");
  a.string("name");
  a.number("sample_rate_hz", {kSampleRateHz, kSampleRateHz}, "Hz");
  m.seed = static_cast<std::uint64_t>(
      a.integer("seed", 0, std::numeric_limits<std::int64_t>::max(), "-"));
  m.smoothing_time_s = a.number("smoothing_time_s", {0.001, 0.2}, "s");
  m.master_gain_db = a.number("master_gain_db", {-60.0, 24.0}, "dB");
  m.limiter_knee = a.number("limiter_knee", {0.5, 0.99}, "-");
  a.finish();

  TableReader e = root.table("engine");
  auto& ep = m.engine;
  ep.cylinders = static_cast<int>(e.integer("cylinders", 1, 16, "cylinders"));
  ep.harmonics = static_cast<int>(e.integer("harmonics", 1, kMaxHarmonics, "harmonics"));
  ep.level_dbfs = e.number("level_dbfs", {-120.0, 0.0}, "dBFS");
  ep.idle_speed_rpm = e.number("idle_speed_rpm", {100.0, 3000.0}, "rpm");
  ep.load_gain_db = e.number("load_gain_db", {0.0, 40.0}, "dB");
  ep.speed_gain_db_per_krpm = e.number("speed_gain_db_per_krpm", {0.0, 12.0}, "dB/krpm");
  ep.slope_no_load = e.number("slope_no_load", {0.0, 4.0}, "-");
  ep.slope_full_load = e.number("slope_full_load", {0.0, 4.0}, "-");
  if (ep.slope_full_load > ep.slope_no_load) {
    e.fail("slope_full_load",
           "must not exceed slope_no_load (load brings out the upper harmonics)");
  }
  ep.cycle_amplitude_jitter = e.number("cycle_amplitude_jitter", {0.0, 0.5}, "-");
  ep.cycle_period_jitter = e.number("cycle_period_jitter", {0.0, 0.05}, "-");
  ep.combustion_noise_db = e.number("combustion_noise_db", {-80.0, 0.0}, "dB");
  ep.combustion_noise_load_db = e.number("combustion_noise_load_db", {0.0, 30.0}, "dB");
  ep.combustion_noise_hz = e.number("combustion_noise_hz", {100.0, 10000.0}, "Hz");
  ep.audible_from_rpm = e.number("audible_from_rpm", {1.0, 2000.0}, "rpm");
  e.finish();

  m.rolling = read_band(root.table("rolling"), false);
  m.wind = read_band(root.table("wind"), true);

  TableReader q = root.table("squeal");
  auto& sp = m.squeal;
  sp.slip_ratio_threshold = q.number("slip_ratio_threshold", {0.001, 1.0}, "-");
  sp.slip_ratio_full = q.number("slip_ratio_full", {0.002, 2.0}, "-");
  if (sp.slip_ratio_full <= sp.slip_ratio_threshold)
    q.fail("slip_ratio_full", "must be above slip_ratio_threshold");
  sp.slip_angle_threshold_rad = q.number("slip_angle_threshold_rad", {0.001, 1.0}, "rad");
  sp.slip_angle_full_rad = q.number("slip_angle_full_rad", {0.002, 1.5}, "rad");
  if (sp.slip_angle_full_rad <= sp.slip_angle_threshold_rad)
    q.fail("slip_angle_full_rad", "must be above slip_angle_threshold_rad");
  sp.min_speed_mps = q.number("min_speed_mps", {0.1, 20.0}, "m/s");
  sp.frequency_hz = q.number("frequency_hz", {100.0, 8000.0}, "Hz");
  sp.frequency_rise_hz = q.number("frequency_rise_hz", {0.0, 4000.0}, "Hz");
  sp.wander_hz = q.number("wander_hz", {0.0, 500.0}, "Hz");
  sp.q = q.number("q", {2.0, 200.0}, "-");
  sp.tone_fraction = q.number("tone_fraction", {0.0, 1.0}, "-");
  sp.level_dbfs = q.number("level_dbfs", {-120.0, 0.0}, "dBFS");
  q.finish();

  TableReader b = root.table("brake");
  m.brake.level_dbfs = b.number("level_dbfs", {-120.0, 0.0}, "dBFS");
  m.brake.full_speed_mps = b.number("full_speed_mps", {0.5, 100.0}, "m/s");
  m.brake.centre_hz = b.number("centre_hz", {20.0, 16000.0}, "Hz");
  m.brake.q = b.number("q", {0.2, 20.0}, "-");
  b.finish();

  TableReader g = root.table("gear_whine");
  m.gear_whine.mesh_order = g.number("mesh_order", {1.0, 200.0}, "-");
  m.gear_whine.forward_level_dbfs = g.number("forward_level_dbfs", {-120.0, 0.0}, "dBFS");
  m.gear_whine.reverse_level_dbfs = g.number("reverse_level_dbfs", {-120.0, 0.0}, "dBFS");
  m.gear_whine.no_load_fraction = g.number("no_load_fraction", {0.0, 1.0}, "-");
  g.finish();

  TableReader v = root.table("environment");
  m.environment.level_dbfs = v.number("level_dbfs", {-120.0, 0.0}, "dBFS");
  m.environment.lowpass_hz = v.number("lowpass_hz", {20.0, 16000.0}, "Hz");
  m.environment.default_level = v.number("default_level", {0.0, 1.0}, "-");
  v.finish();

  root.finish();
  finalize(m);
  return m;
}

AudioModel load_audio_model(const std::filesystem::path& file) {
  return read_audio_model(config::Document::load(file));
}

}  // namespace drivesim::audio
