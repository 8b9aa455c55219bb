// Vehicle sound synthesis: see synth.hpp and docs/audio.md.

#include "drivesim/audio/synth.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace drivesim::audio {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kTwoPi = 2.0 * std::numbers::pi;
constexpr double kNyquistGuard = 0.45 * kSampleRateHz;  // Hz: tones fade out from 0.40 fs
constexpr double kNyquistFade = 0.05 * kSampleRateHz;
constexpr double kCycleGainTimeS = 0.002;  // s: glide of the per-cycle level variation
constexpr double kWanderHz = 2.0;          // Hz: bandwidth of the squeal pitch wander

double db_to_lin(double db) { return std::pow(10.0, db / 20.0); }

// ---- noise -------------------------------------------------------------------------------
std::uint64_t splitmix64(std::uint64_t& x) {
  std::uint64_t z = (x += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

Rng seeded(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t x = seed ^ (0xD1B54A32D192ED03ull * (stream + 1));
  Rng r;
  for (auto& w : r.s) w = splitmix64(x);
  return r;
}

inline std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

inline std::uint64_t next(Rng& r) noexcept {
  auto& s = r.s;
  const std::uint64_t result = rotl(s[1] * 5, 7) * 9;
  const std::uint64_t t = s[1] << 17;
  s[2] ^= s[0];
  s[3] ^= s[1];
  s[1] ^= s[2];
  s[0] ^= s[3];
  s[2] ^= t;
  s[3] = rotl(s[3], 45);
  return result;
}

// Uniform in [-1, 1): variance 1/3.
inline double white(Rng& r) noexcept {
  return static_cast<double>(next(r) >> 11) * (2.0 / 9007199254740992.0) - 1.0;
}
constexpr double kWhiteRms = 0.57735026918962576;  // 1/√3

// Approximately normal, zero mean, unit variance (Irwin–Hall of 4 uniforms).
inline double gauss(Rng& r) noexcept {
  return (white(r) + white(r) + white(r) + white(r)) * 0.8660254037844386;
}

// ---- filters -----------------------------------------------------------------------------
BiquadCoeffs bandpass(double f0_hz, double q) {
  const double w0 = kTwoPi * f0_hz / kSampleRateHz;
  const double alpha = std::sin(w0) / (2.0 * q);
  const double a0 = 1.0 + alpha;
  return {alpha / a0, 0.0, -alpha / a0, -2.0 * std::cos(w0) / a0, (1.0 - alpha) / a0};
}

BiquadCoeffs lowpass(double f0_hz, double q) {
  const double w0 = kTwoPi * f0_hz / kSampleRateHz;
  const double alpha = std::sin(w0) / (2.0 * q);
  const double c = std::cos(w0);
  const double a0 = 1.0 + alpha;
  return {(1.0 - c) / 2.0 / a0, (1.0 - c) / a0, (1.0 - c) / 2.0 / a0, -2.0 * c / a0,
          (1.0 - alpha) / a0};
}

inline double step(const BiquadCoeffs& c, Biquad& z, double x) noexcept {
  const double y = c.b0 * x + z.z1;
  z.z1 = c.b1 * x - c.a1 * y + z.z2;
  z.z2 = c.b2 * x - c.a2 * y;
  return y;
}

// Gain that makes white(·) filtered by c have unit RMS: from the impulse response's energy.
double unit_rms_gain(const BiquadCoeffs& c) {
  Biquad z;
  double energy = 0.0;
  double x = 1.0;
  for (int n = 0; n < (1 << 22); ++n) {
    const double y = step(c, z, x);
    x = 0.0;
    energy += y * y;
    if (n > 1024 && std::abs(z.z1) + std::abs(z.z2) < 1e-14 * (1.0 + energy)) break;
  }
  return 1.0 / (kWhiteRms * std::sqrt(energy));
}

// Glide x towards target by a one-pole step; lands exactly (no denormal tails).
inline void glide(double& x, double target, double c) noexcept {
  x += c * (target - x);
  if (std::abs(x - target) < 1e-12) x = target;
}

inline double clamp01(double x) noexcept { return std::clamp(x, 0.0, 1.0); }

double clean(double v, std::uint64_t& bad) noexcept {
  if (std::isfinite(v)) return v;
  ++bad;
  return 0.0;
}

// 0 at rpm 0, 1 from `from_rpm` up, smooth in between.
double audible(double rpm, double from_rpm) noexcept {
  const double u = clamp01(rpm / std::max(from_rpm, 1.0));
  return u * u * (3.0 - 2.0 * u);
}

double nyquist_fade(double f_hz) noexcept { return clamp01((kNyquistGuard - f_hz) / kNyquistFade); }

}  // namespace

const char* component_name(Component c) noexcept {
  switch (c) {
    case Component::kEngine:
      return "engine";
    case Component::kRolling:
      return "rolling";
    case Component::kSqueal:
      return "squeal";
    case Component::kWind:
      return "wind";
    case Component::kBrake:
      return "brake";
    case Component::kGearWhine:
      return "gear_whine";
    case Component::kEnvironment:
      return "environment";
  }
  return "?";
}

void finalize(AudioModel& m) {
  auto& d = m.d;
  d.smoothing_coeff = 1.0 - std::exp(-1.0 / (std::max(m.smoothing_time_s, 1e-5) * kSampleRateHz));
  d.cycle_gain_coeff = 1.0 - std::exp(-1.0 / (kCycleGainTimeS * kSampleRateHz));
  d.rolling_bp = bandpass(m.rolling.centre_hz, m.rolling.q);
  d.wind_bp = bandpass(m.wind.centre_hz, m.wind.q);
  d.brake_bp = bandpass(m.brake.centre_hz, m.brake.q);
  d.env_lp = lowpass(m.environment.lowpass_hz, std::numbers::sqrt2 / 2.0);
  d.combustion_bp = bandpass(m.engine.combustion_noise_hz, 0.8);
  d.gust_lp = lowpass(std::max(m.wind.gust_rate_hz, 0.05), std::numbers::sqrt2 / 2.0);
  d.wander_lp = lowpass(kWanderHz, std::numbers::sqrt2 / 2.0);
  d.rolling_norm = unit_rms_gain(d.rolling_bp);
  d.wind_norm = unit_rms_gain(d.wind_bp);
  d.brake_norm = unit_rms_gain(d.brake_bp);
  d.env_norm = unit_rms_gain(d.env_lp);
  d.combustion_norm = unit_rms_gain(d.combustion_bp);
  d.gust_norm = unit_rms_gain(d.gust_lp);
  d.wander_norm = unit_rms_gain(d.wander_lp);

  // Harmonic amplitudes are normalised so that the no-load spectrum has unit RMS: flattening
  // the slope under load then adds upper-harmonic energy without taking it from the
  // fundamental.
  double e = 0.0;
  for (int k = 1; k <= m.engine.harmonics; ++k) {
    const double a = std::pow(static_cast<double>(k), -m.engine.slope_no_load);
    e += 0.5 * a * a;
  }
  d.engine_level = db_to_lin(m.engine.level_dbfs) / std::sqrt(std::max(e, 1e-30));
  d.combustion_level = db_to_lin(m.engine.level_dbfs + m.engine.combustion_noise_db);
  d.rolling_level = db_to_lin(m.rolling.level_dbfs);
  d.wind_level = db_to_lin(m.wind.level_dbfs);
  d.squeal_level = db_to_lin(m.squeal.level_dbfs);
  d.brake_level = db_to_lin(m.brake.level_dbfs);
  d.env_level = db_to_lin(m.environment.level_dbfs);
  d.master_gain = db_to_lin(m.master_gain_db);
  d.whine_forward = db_to_lin(m.gear_whine.forward_level_dbfs);
  d.whine_reverse = db_to_lin(m.gear_whine.reverse_level_dbfs);
}

AudioState make_state(const AudioModel& m, std::uint64_t seed) {
  AudioState s;
  s.rng_engine = seeded(seed, 0);
  s.rng_combustion = seeded(seed, 1);
  s.rng_rolling = seeded(seed, 2);
  s.rng_wind = seeded(seed, 3);
  s.rng_squeal = seeded(seed, 4);
  s.rng_brake = seeded(seed, 5);
  s.rng_env = seeded(seed, 6);
  s.rng_gust = seeded(seed, 7);
  // Fixed random phase per harmonic: a natural timbre rather than a click train. The
  // fundamental keeps phase 0.
  for (int k = 0; k < kMaxHarmonics; ++k) {
    const double phi = k == 0 ? 0.0 : kPi * white(s.rng_engine);
    s.harm_cos[k] = std::cos(phi);
    s.harm_sin[k] = std::sin(phi);
  }
  s.squeal_hz = m.squeal.frequency_hz;
  s.squeal_coeffs = bandpass(s.squeal_hz, m.squeal.q);
  return s;
}

AudioState make_state(const AudioModel& m) { return make_state(m, m.seed); }

void reset_meters(AudioState& s) noexcept {
  s.samples = 0;
  s.limited_samples = 0;
  s.nonfinite_inputs = 0;
  s.nonfinite_samples = 0;
  s.peak = 0.0;
  s.energy.fill(0.0);
  s.energy_out = 0.0;
}

double to_dbfs(double linear) noexcept {
  return linear > 1e-10 ? 20.0 * std::log10(linear) : -200.0;
}

double component_rms_dbfs(const AudioState& s, Component c) noexcept {
  if (s.samples == 0) return -200.0;
  return to_dbfs(std::sqrt(s.energy[static_cast<std::size_t>(c)] / static_cast<double>(s.samples)));
}

double output_rms_dbfs(const AudioState& s) noexcept {
  if (s.samples == 0) return -200.0;
  return to_dbfs(std::sqrt(s.energy_out / static_cast<double>(s.samples)));
}

void render(const AudioModel& m, AudioState& s, const AudioInputs& raw,
            std::span<float> out) noexcept {
  const auto& d = m.d;
  const double c = d.smoothing_coeff;
  const std::uint32_t on = m.enabled;

  // ---- targets for this block (sanitised inputs) -----------------------------------------
  const double v = std::abs(clean(raw.speed_mps, s.nonfinite_inputs));
  const double rpm = std::abs(clean(raw.engine_speed_radps, s.nonfinite_inputs)) * 60.0 / kTwoPi;
  const double load = clamp01(clean(raw.engine_load, s.nonfinite_inputs));
  const double kappa = std::abs(clean(raw.slip_ratio_max, s.nonfinite_inputs));
  const double alpha = std::abs(clean(raw.slip_angle_max_rad, s.nonfinite_inputs));
  const double brake = clamp01(clean(raw.brake, s.nonfinite_inputs));
  const double env = clamp01(clean(raw.environment_level, s.nonfinite_inputs));

  const auto& ep = m.engine;
  const int harmonics = std::clamp(ep.harmonics, 1, kMaxHarmonics);
  const double fire_hz_target = rpm / 60.0 * static_cast<double>(ep.cylinders) / 2.0;
  const double engine_gain =
      d.engine_level * audible(rpm, ep.audible_from_rpm) *
      db_to_lin(ep.load_gain_db * load +
                ep.speed_gain_db_per_krpm * std::max(rpm - ep.idle_speed_rpm, 0.0) / 1000.0);
  const double slope = ep.slope_no_load + (ep.slope_full_load - ep.slope_no_load) * load;
  std::array<double, kMaxHarmonics> harm_target{};
  if (on & bit(Component::kEngine)) {
    for (int k = 0; k < harmonics; ++k) {
      const double order = static_cast<double>(k + 1);
      harm_target[k] = engine_gain * std::pow(order, -slope) * nyquist_fade(order * fire_hz_target);
    }
  }
  const double combustion_target =
      (on & bit(Component::kEngine))
          ? d.combustion_level * audible(rpm, ep.audible_from_rpm) *
                db_to_lin(ep.combustion_noise_load_db * load + ep.load_gain_db * load)
          : 0.0;

  auto band_amp = [&](const NoiseBandParams& p, double level) {
    const double u = std::min(v / p.reference_speed_mps, 4.0);
    return level * std::pow(u, 0.5 * p.power_exponent);
  };
  const double rolling_target =
      (on & bit(Component::kRolling)) ? band_amp(m.rolling, d.rolling_level) : 0.0;
  const double wind_target = (on & bit(Component::kWind)) ? band_amp(m.wind, d.wind_level) : 0.0;
  const double brake_target =
      (on & bit(Component::kBrake))
          ? d.brake_level * brake * clamp01(v / std::max(m.brake.full_speed_mps, 0.1))
          : 0.0;
  const double env_target = (on & bit(Component::kEnvironment)) ? d.env_level * env : 0.0;

  const auto& sp = m.squeal;
  const double excess =
      std::max(kappa > sp.slip_ratio_threshold
                   ? clamp01((kappa - sp.slip_ratio_threshold) /
                             std::max(sp.slip_ratio_full - sp.slip_ratio_threshold, 1e-6))
                   : 0.0,
               alpha > sp.slip_angle_threshold_rad
                   ? clamp01((alpha - sp.slip_angle_threshold_rad) /
                             std::max(sp.slip_angle_full_rad - sp.slip_angle_threshold_rad, 1e-6))
                   : 0.0);
  const double squeal_target = (on & bit(Component::kSqueal))
                                   ? excess * clamp01(v / std::max(sp.min_speed_mps, 0.01) - 1.0)
                                   : 0.0;
  const double squeal_hz_target = sp.frequency_hz + sp.frequency_rise_hz * excess;
  // The narrow band follows the pitch block by block (a few trig calls, no allocation).
  s.squeal_coeffs = bandpass(std::clamp(s.squeal_hz, 20.0, 0.4 * kSampleRateHz), sp.q);
  const double squeal_bp_norm = std::sqrt(sp.q * kSampleRateHz / (kPi * s.squeal_hz)) / kWhiteRms;
  const double tone_a = std::sqrt(2.0 * clamp01(sp.tone_fraction));
  const double noise_a = std::sqrt(1.0 - clamp01(sp.tone_fraction));

  const auto& gw = m.gear_whine;
  const double whine_hz_target = gw.mesh_order * rpm / 60.0;
  const double whine_target =
      (on & bit(Component::kGearWhine)) && raw.gear != 0
          ? std::numbers::sqrt2 * (raw.gear < 0 ? d.whine_reverse : d.whine_forward) *
                (gw.no_load_fraction + (1.0 - gw.no_load_fraction) * load) *
                audible(rpm, ep.audible_from_rpm) * nyquist_fade(whine_hz_target)
          : 0.0;

  // ---- per sample ------------------------------------------------------------------------
  const double inv_fs = 1.0 / kSampleRateHz;
  const double gust_depth = m.wind.gust_depth;
  const double knee = std::clamp(m.limiter_knee, 0.1, 0.999);
  for (float& o : out) {
    // Engine: firing-order harmonics via the phasor recurrence e^{ikθ} = e^{iθ}·e^{i(k-1)θ}.
    glide(s.fire_hz, fire_hz_target, c);
    s.fire_phase += s.fire_hz / s.cycle_period_factor * inv_fs;
    if (s.fire_phase >= 1.0) {  // a new firing cycle: draw its variation
      s.fire_phase -= std::floor(s.fire_phase);
      s.cycle_gain_target = std::max(0.0, 1.0 + ep.cycle_amplitude_jitter * gauss(s.rng_engine));
      s.cycle_period_factor =
          std::clamp(1.0 + ep.cycle_period_jitter * gauss(s.rng_engine), 0.5, 1.5);
    }
    glide(s.cycle_gain, s.cycle_gain_target, d.cycle_gain_coeff);
    const double theta = kTwoPi * s.fire_phase;
    const double wr = std::cos(theta), wi = std::sin(theta);
    double pr = wr, pi = wi, harm = 0.0;
    for (int k = 0; k < harmonics; ++k) {
      glide(s.harm_amp[k], harm_target[k], c);
      harm += s.harm_amp[k] * (pi * s.harm_cos[k] + pr * s.harm_sin[k]);
      const double nr = pr * wr - pi * wi;
      pi = pr * wi + pi * wr;
      pr = nr;
    }
    glide(s.combustion_amp, combustion_target, c);
    const double pulse = 0.25 * (1.0 + wr) * (1.0 + wr) * 1.9123657749350298;  // unit mean square
    const double combustion = s.combustion_amp * pulse * d.combustion_norm *
                              step(d.combustion_bp, s.combustion_bp, white(s.rng_combustion));
    const double engine = s.cycle_gain * (harm + combustion);

    // Noise bands
    glide(s.rolling_amp, rolling_target, c);
    const double rolling =
        s.rolling_amp * d.rolling_norm * step(d.rolling_bp, s.rolling_bp, white(s.rng_rolling));
    glide(s.wind_amp, wind_target, c);
    const double gust = d.gust_norm * step(d.gust_lp, s.gust_lp, white(s.rng_gust));
    const double wind = s.wind_amp * std::max(0.0, 1.0 + gust_depth * gust) * d.wind_norm *
                        step(d.wind_bp, s.wind_bp, white(s.rng_wind));
    glide(s.brake_amp, brake_target, c);
    const double brk =
        s.brake_amp * d.brake_norm * step(d.brake_bp, s.brake_bp, white(s.rng_brake));
    glide(s.env_amp, env_target, c);
    const double ambience = s.env_amp * d.env_norm * step(d.env_lp, s.env_lp, white(s.rng_env));

    // Squeal: a tone with a slowly wandering pitch plus narrow-band noise around it.
    glide(s.squeal_amount, squeal_target, c);
    const double wander =
        sp.wander_hz * d.wander_norm * step(d.wander_lp, s.wander_lp, white(s.rng_squeal));
    glide(s.squeal_hz, squeal_hz_target, c);
    s.squeal_phase += std::max(s.squeal_hz + wander, 0.0) * inv_fs;
    s.squeal_phase -= std::floor(s.squeal_phase);
    const double band = squeal_bp_norm * step(s.squeal_coeffs, s.squeal_bp, white(s.rng_squeal));
    const double squeal = s.squeal_amount * d.squeal_level *
                          (tone_a * std::sin(kTwoPi * s.squeal_phase) + noise_a * band);

    // Gear whine
    glide(s.whine_amp, whine_target, c);
    glide(s.whine_hz, whine_hz_target, c);
    s.whine_phase += s.whine_hz * inv_fs;
    s.whine_phase -= std::floor(s.whine_phase);
    const double whine = s.whine_amp * std::sin(kTwoPi * s.whine_phase);

    s.energy[0] += engine * engine;
    s.energy[1] += rolling * rolling;
    s.energy[2] += squeal * squeal;
    s.energy[3] += wind * wind;
    s.energy[4] += brk * brk;
    s.energy[5] += whine * whine;
    s.energy[6] += ambience * ambience;

    double y = d.master_gain * (engine + rolling + squeal + wind + brk + whine + ambience);
    if (!std::isfinite(y)) {  // never expected; recover rather than emit NaN forever
      ++s.nonfinite_samples;
      s.combustion_bp = s.rolling_bp = s.wind_bp = s.brake_bp = s.env_lp = s.gust_lp = s.wander_lp =
          s.squeal_bp = Biquad{};
      y = 0.0;
    }
    const double ay = std::abs(y);
    if (ay > knee) {  // soft limiter: continuous slope at the knee, never beyond ±1
      ++s.limited_samples;
      y = std::copysign(knee + (1.0 - knee) * std::tanh((ay - knee) / (1.0 - knee)), y);
    }
    s.peak = std::max(s.peak, std::abs(y));
    s.energy_out += y * y;
    o = static_cast<float>(y);
  }
  s.samples += out.size();
}

}  // namespace drivesim::audio
