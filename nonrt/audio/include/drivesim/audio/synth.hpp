#pragma once
// Vehicle sound synthesis (no sample playback): engine firing-order harmonics shaped by load with
// cycle-to-cycle variation, tyre rolling noise, tyre squeal above a slip threshold, wind noise,
// brake friction noise, gear whine and environment ambience. docs/audio.md has the model.
//
// Model/state split as in MuJoCo: AudioModel is constant after configure (load_audio_model in
// config.hpp, or filled by hand in tests); AudioState holds every filter memory, oscillator
// phase, smoother and noise generator in fixed-size members (no heap at all), so render() is
// a pure function of (model, state, inputs) — rt-safe: no allocation, no I/O, no locks,
// deterministic for a seed (bit-identical output for the same seed and inputs).

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

namespace drivesim::audio {

inline constexpr double kSampleRateHz = 48000.0;  // the only rate: sinks and files run at 48 kHz
inline constexpr int kMaxHarmonics = 32;          // firing-order harmonics per engine

// The sound sources, for masks and meters.
enum class Component : std::uint32_t {
  kEngine = 0,       // firing-order harmonics and combustion noise
  kRolling = 1,      // tyre/road rolling noise
  kSqueal = 2,       // tyre squeal
  kWind = 3,         // aerodynamic noise
  kBrake = 4,        // brake friction noise
  kGearWhine = 5,    // transmission gear mesh tone
  kEnvironment = 6,  // scenario ambience
};
inline constexpr std::size_t kComponents = 7;
inline constexpr std::uint32_t kAllComponents = (1u << kComponents) - 1u;
constexpr std::uint32_t bit(Component c) noexcept { return 1u << static_cast<std::uint32_t>(c); }
const char* component_name(Component c) noexcept;

// One second-order section's coefficients (RBJ cookbook; a0 normalised to 1).
struct BiquadCoeffs {
  double b0 = 1.0, b1 = 0.0, b2 = 0.0, a1 = 0.0, a2 = 0.0;
};

struct EngineParams {
  int cylinders = 4;                      // 4-stroke: firing frequency = rpm/60 · cylinders/2
  int harmonics = 16;                     // firing-order harmonics synthesised (≤ kMaxHarmonics)
  double level_dbfs = -24.0;              // dBFS RMS of the harmonics at idle, no load
  double idle_speed_rpm = 750.0;          // rpm: reference speed of level_dbfs
  double load_gain_db = 10.0;             // dB added at full load (linear in load)
  double speed_gain_db_per_krpm = 1.5;    // dB per 1000 rpm above idle
  double slope_no_load = 1.6;             // harmonic k amplitude ∝ k^-slope at no load
  double slope_full_load = 0.7;           // ... at full load (more upper harmonics)
  double cycle_amplitude_jitter = 0.08;   // relative std dev of the level per firing cycle
  double cycle_period_jitter = 0.004;     // relative std dev of the period per firing cycle
  double combustion_noise_db = -14.0;     // dB re. the harmonics: firing-gated noise, no load
  double combustion_noise_load_db = 6.0;  // dB added to it at full load
  double combustion_noise_hz = 1800.0;    // Hz: centre of its band (Q 0.8)
  double audible_from_rpm = 250.0;        // rpm: silent at 0, full level from here up
};

struct NoiseBandParams {      // band-limited noise whose power grows as a power of speed
  double level_dbfs = -30.0;  // dBFS RMS at reference_speed_mps
  double reference_speed_mps = 27.8;
  double power_exponent = 3.0;  // power ∝ (v / v_ref)^power_exponent
  double centre_hz = 800.0;     // Hz: band-pass centre
  double q = 0.7;               // band-pass quality factor
  double gust_depth = 0.0;      // relative depth of a slow random level modulation (wind)
  double gust_rate_hz = 0.5;    // Hz: bandwidth of that modulation
};

struct SquealParams {
  double slip_ratio_threshold = 0.08;      // |κ| below this: no squeal at all
  double slip_ratio_full = 0.30;           // |κ| at full squeal
  double slip_angle_threshold_rad = 0.08;  // |α| below this: no squeal
  double slip_angle_full_rad = 0.20;       // |α| at full squeal
  double min_speed_mps = 1.5;              // below this the tyre does not sing
  double frequency_hz = 950.0;             // Hz: squeal pitch at onset
  double frequency_rise_hz = 250.0;        // Hz added at full squeal
  double wander_hz = 25.0;                 // Hz: slow random pitch wander (std dev)
  double q = 30.0;                         // quality factor of the narrow band
  double tone_fraction = 0.6;              // share of the pure tone (rest: narrow-band noise)
  double level_dbfs = -16.0;               // dBFS RMS at full squeal
};

struct BrakeParams {
  double level_dbfs = -40.0;     // dBFS RMS at full brake and full_speed_mps
  double full_speed_mps = 15.0;  // m/s: level grows linearly with speed up to here
  double centre_hz = 3000.0;     // Hz
  double q = 1.2;
};

struct GearWhineParams {
  double mesh_order = 29.0;           // mesh frequency / crank rotation frequency
  double forward_level_dbfs = -52.0;  // dBFS RMS in a forward gear, full load
  double reverse_level_dbfs = -36.0;  // dBFS RMS in reverse (straight-cut gears), full load
  double no_load_fraction = 0.4;      // share of the level at no load
};

struct EnvironmentParams {
  double level_dbfs = -30.0;   // dBFS RMS at environment level 1
  double lowpass_hz = 300.0;   // Hz: ambience is low-passed noise (distant traffic, rumble)
  double default_level = 0.3;  // 0…1: used when the scenario or command line gives none
};

// Constant after configure. Coefficients derived from the parameters live here too.
struct AudioModel {
  double smoothing_time_s = 0.015;  // one-pole time constant of every parameter smoother
  double master_gain_db = 0.0;
  double limiter_knee = 0.9;               // |x| above this is soft-limited towards 1.0 (counted)
  std::uint64_t seed = 1;                  // default seed of make_state
  std::uint32_t enabled = kAllComponents;  // Component bits: tests solo one source

  EngineParams engine;
  NoiseBandParams rolling;
  NoiseBandParams wind;
  SquealParams squeal;
  BrakeParams brake;
  GearWhineParams gear_whine;
  EnvironmentParams environment;

  // Derived by finalize(): filter coefficients and the gains that give each noise band unit
  // RMS before its level is applied.
  struct Derived {
    double smoothing_coeff = 0.0;  // per sample
    double cycle_gain_coeff = 0.0;
    BiquadCoeffs rolling_bp, wind_bp, brake_bp, env_lp, combustion_bp, gust_lp, wander_lp;
    double rolling_norm = 1.0, wind_norm = 1.0, brake_norm = 1.0, env_norm = 1.0;
    double combustion_norm = 1.0, gust_norm = 1.0, wander_norm = 1.0;
    double engine_level = 0.0, combustion_level = 0.0, rolling_level = 0.0, wind_level = 0.0;
    double squeal_level = 0.0, brake_level = 0.0, env_level = 0.0, master_gain = 1.0;
    double whine_forward = 0.0, whine_reverse = 0.0;
  } d;
};

// Computes AudioModel::d from the parameters (configure time; not rt-safe in spirit, though it
// does not allocate). Call after changing any parameter.
void finalize(AudioModel& m);

// What the synthesiser listens to, once per block. SI units.
struct AudioInputs {
  double speed_mps = 0.0;           // vehicle speed over ground (sign ignored)
  double engine_speed_radps = 0.0;  // crankshaft speed
  double engine_load = 0.0;         // 0…1 (throttle is an acceptable proxy)
  int gear = 0;                     // -1 reverse, 0 neutral/park, 1… forward
  double slip_ratio_max = 0.0;      // max |κ| over the four tyres
  double slip_angle_max_rad = 0.0;  // max |α| over the four tyres
  double brake = 0.0;               // 0…1 pedal
  double environment_level = 0.0;   // 0…1 ambience level from the scenario
};

struct Biquad {  // transposed direct form II memory
  double z1 = 0.0, z2 = 0.0;
};

struct Rng {  // xoshiro256** seeded by splitmix64: deterministic, fast, no state on the heap
  std::array<std::uint64_t, 4> s{};
};

// Everything that changes while rendering. Fixed size; copyable (a copy continues identically).
struct AudioState {
  // Noise sources, one per use, so enabling one component never shifts another's sequence.
  Rng rng_engine, rng_combustion, rng_rolling, rng_wind, rng_squeal, rng_brake, rng_env, rng_gust;

  // Engine
  double fire_phase = 0.0;  // cycles of the firing frequency [0, 1)
  double fire_hz = 0.0;     // smoothed firing frequency
  double cycle_gain = 1.0;  // smoothed per-cycle level variation
  double cycle_gain_target = 1.0;
  double cycle_period_factor = 1.0;              // this cycle's period variation
  std::array<double, kMaxHarmonics> harm_amp{};  // smoothed harmonic amplitudes
  std::array<double, kMaxHarmonics> harm_cos{};  // fixed phase offset of each harmonic
  std::array<double, kMaxHarmonics> harm_sin{};
  double combustion_amp = 0.0;
  Biquad combustion_bp;

  // Noise bands and their smoothed amplitudes
  Biquad rolling_bp, wind_bp, brake_bp, env_lp, gust_lp, wander_lp;
  double rolling_amp = 0.0, wind_amp = 0.0, brake_amp = 0.0, env_amp = 0.0;

  // Squeal
  double squeal_amount = 0.0;  // smoothed 0…1
  double squeal_phase = 0.0;   // cycles
  double squeal_hz = 0.0;      // smoothed pitch
  Biquad squeal_bp;
  BiquadCoeffs squeal_coeffs;  // recomputed per block

  // Gear whine
  double whine_phase = 0.0;
  double whine_hz = 0.0;
  double whine_amp = 0.0;

  // Counters and meters (since reset_meters / make_state)
  std::uint64_t samples = 0;
  std::uint64_t limited_samples = 0;         // samples that went through the soft limiter
  std::uint64_t nonfinite_inputs = 0;        // input fields replaced by 0
  std::uint64_t nonfinite_samples = 0;       // output samples replaced by 0 (filters reset)
  double peak = 0.0;                         // max |output|
  std::array<double, kComponents> energy{};  // Σ x² per component (before master and limiter)
  double energy_out = 0.0;                   // Σ y² of the output
};

AudioState make_state(const AudioModel& m, std::uint64_t seed);  // rt-safe (no heap)
AudioState make_state(const AudioModel& m);                      // with m.seed
void reset_meters(AudioState& s) noexcept;
// RMS in dBFS (-inf → -200) of one component, or of the output, since the last reset.
double component_rms_dbfs(const AudioState& s, Component c) noexcept;
double output_rms_dbfs(const AudioState& s) noexcept;
double to_dbfs(double linear) noexcept;

// Fills `out` (any length, mono, 48 kHz, full scale ±1) for `in`. Targets are taken from `in`
// at the start of the block; every level and frequency glides to them with the model's
// smoothing time constant per sample, so block boundaries never click. rt-safe.
void render(const AudioModel& m, AudioState& s, const AudioInputs& in,
            std::span<float> out) noexcept;

}  // namespace drivesim::audio
