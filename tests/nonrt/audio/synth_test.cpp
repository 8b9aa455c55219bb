// Tests of nonrt/audio/src/synth.cpp: spectra, levels, slip threshold, smoothing,
// determinism and the absence of allocation in render().

#include "drivesim/audio/synth.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "alloc_counter.hpp"
#include "audio_test_support.hpp"
#include "spectrum.hpp"

namespace drivesim::audio {
namespace {

using test::band_power;
using test::db;
using test::peak_frequency;
using test::power_at;
using test::render_for;
using test::rpm_to_radps;
using test::sedan;

AudioInputs cruise(double rpm, double load, double speed_mps = 0.0) {
  AudioInputs in;
  in.engine_speed_radps = rpm_to_radps(rpm);
  in.engine_load = load;
  in.speed_mps = speed_mps;
  in.gear = speed_mps > 0 ? 3 : 0;
  return in;
}

// The steady part of a render: settle first (smoothers, filters), then take `seconds`.
std::vector<float> steady(const AudioModel& m, const AudioInputs& in, double seconds,
                          std::uint64_t seed = 7) {
  AudioState s = make_state(m, seed);
  render_for(m, s, in, 0.3);
  return render_for(m, s, in, seconds);
}

// ---- engine -----------------------------------------------------------------------------

TEST(AudioEngine, SpectrumPeaksAtFiringFrequency) {
  // 4 cylinders, 4-stroke: 3000 rpm → 50 rev/s · 2 firings per rev = 100 Hz.
  const AudioModel m = sedan(bit(Component::kEngine));
  for (double load : {0.0, 0.5, 1.0}) {
    const auto x = steady(m, cruise(3000, load), 1.0);
    const double f = peak_frequency(x, 10.0, 2000.0, 1.0);
    EXPECT_NEAR(f, 100.0, 1.0) << "load " << load;
  }
}

TEST(AudioEngine, FiringFrequencyFollowsCylindersAndSpeedInTheFullMix) {
  AudioModel m = sedan();
  m.engine.cylinders = 6;
  finalize(m);
  // 6 cylinders at 2400 rpm → 40 rev/s · 3 = 120 Hz, with road, wind and ambience present.
  AudioInputs in = cruise(2400, 0.4, 20.0);
  in.environment_level = 0.5;
  const auto x = steady(m, in, 1.0);
  const double f = peak_frequency(x, 10.0, 4000.0, 1.0);
  EXPECT_NEAR(f, 120.0, 1.0);
  // And the fundamental stands well clear of the spectrum's floor half-way between harmonics.
  EXPECT_GT(db(power_at(x, 120.0)) - db(power_at(x, 180.0)), 20.0);
}

TEST(AudioEngine, LoadRaisesTheUpperHarmonics) {
  const AudioModel m = sedan(bit(Component::kEngine));
  const auto idle = steady(m, cruise(3000, 0.0), 1.0);
  const auto full = steady(m, cruise(3000, 1.0), 1.0);
  auto harmonic = [](const std::vector<float>& x, int k) {
    return db(band_power(x, 100.0 * k - 2.0, 100.0 * k + 2.0, 1.0));
  };
  double upper_idle = 0.0, upper_full = 0.0;
  for (int k = 5; k <= 12; ++k) {
    upper_idle += band_power(idle, 100.0 * k - 2.0, 100.0 * k + 2.0, 1.0);
    upper_full += band_power(full, 100.0 * k - 2.0, 100.0 * k + 2.0, 1.0);
  }
  const double fund_idle = harmonic(idle, 1), fund_full = harmonic(full, 1);
  const double rel_idle = db(upper_idle) - fund_idle;  // upper harmonics re. the fundamental
  const double rel_full = db(upper_full) - fund_full;
  std::printf(
      "[ figures  ] fundamental %.1f → %.1f dB, harmonics 5-12 re. fundamental "
      "%.1f → %.1f dB (load 0 → 1)\n",
      fund_idle, fund_full, rel_idle, rel_full);
  EXPECT_GT(rel_full - rel_idle, 10.0);   // the spectrum flattens: brighter under load
  EXPECT_GT(fund_full, fund_idle + 6.0);  // and louder overall
  EXPECT_GT(harmonic(full, 8), harmonic(idle, 8) + 15.0);
}

TEST(AudioEngine, CycleToCycleVariationIsPresentAndSeeded) {
  // With jitter, consecutive firing cycles differ; without, the waveform repeats exactly.
  AudioModel m = sedan(bit(Component::kEngine));
  m.engine.combustion_noise_db = -80.0;
  finalize(m);
  const AudioInputs in = cruise(3000, 0.5);  // 100 Hz: 480 samples per firing cycle
  auto cycle_rms_spread = [&](const AudioModel& mm) {
    const auto x = steady(mm, in, 0.5);
    double lo = 1e9, hi = 0.0;
    for (std::size_t c = 0; c + 480 <= x.size(); c += 480) {
      double e = 0.0;
      for (std::size_t i = c; i < c + 480; ++i) e += double(x[i]) * x[i];
      lo = std::min(lo, e);
      hi = std::max(hi, e);
    }
    return 10.0 * std::log10(hi / lo);
  };
  const double with_jitter = cycle_rms_spread(m);
  m.engine.cycle_amplitude_jitter = 0.0;
  m.engine.cycle_period_jitter = 0.0;
  finalize(m);
  const double without = cycle_rms_spread(m);
  EXPECT_GT(with_jitter, 0.5);  // dB between the quietest and loudest cycle
  EXPECT_LT(without, 0.05);
}

TEST(AudioEngine, SilentWhenStopped) {
  const AudioModel m = sedan(bit(Component::kEngine) | bit(Component::kGearWhine));
  AudioState s = make_state(m, 1);
  AudioInputs in = cruise(0.0, 0.0);
  in.gear = 1;
  const auto x = render_for(m, s, in, 0.2);
  for (float v : x) ASSERT_EQ(v, 0.0f);
}

// ---- tyres, wind ------------------------------------------------------------------------

TEST(AudioTyres, SquealAppearsOnlyAboveTheSlipThreshold) {
  const AudioModel m = sedan();
  const double thr = m.squeal.slip_ratio_threshold;
  AudioInputs base = cruise(2500, 0.3, 20.0);
  auto with = [&](double kappa, double alpha) {
    AudioInputs in = base;
    in.slip_ratio_max = kappa;
    in.slip_angle_max_rad = alpha;
    return steady(m, in, 1.0);
  };
  const auto none = with(0.0, 0.0);
  // Just below either threshold the output is the very same: no squeal at all.
  const auto below = with(0.95 * thr, 0.95 * m.squeal.slip_angle_threshold_rad);
  ASSERT_EQ(none.size(), below.size());
  EXPECT_EQ(0, std::memcmp(none.data(), below.data(), none.size() * sizeof(float)));

  // Above: a narrow band around the squeal pitch (950 Hz + rise) stands out and grows.
  const double lo = m.squeal.frequency_hz - 100.0;
  const double hi = m.squeal.frequency_hz + m.squeal.frequency_rise_hz + 100.0;
  const double p_none = db(band_power(none, lo, hi, 2.0));
  const double p_light = db(band_power(with(thr + 0.04, 0.0), lo, hi, 2.0));
  const double p_heavy = db(band_power(with(m.squeal.slip_ratio_full, 0.0), lo, hi, 2.0));
  const double p_angle = db(band_power(with(0.0, m.squeal.slip_angle_full_rad), lo, hi, 2.0));
  std::printf(
      "[ figures  ] squeal band %.0f-%.0f Hz: no slip %.1f dB, kappa %.2f %.1f dB, "
      "kappa %.2f %.1f dB, alpha %.2f rad %.1f dB\n",
      lo, hi, p_none, thr + 0.04, p_light, m.squeal.slip_ratio_full, p_heavy,
      m.squeal.slip_angle_full_rad, p_angle);
  EXPECT_GT(p_light, p_none + 6.0);
  EXPECT_GT(p_heavy, p_light + 6.0);
  EXPECT_GT(p_angle, p_none + 15.0);
  // Tonal: the band's peak is far above its median (a narrow line, not a broad hump).
  const auto heavy = with(m.squeal.slip_ratio_full, 0.0);
  const double f_peak = peak_frequency(heavy, lo, hi, 2.0);
  EXPECT_GT(db(power_at(heavy, f_peak)) - db(power_at(heavy, lo)), 20.0);
}

TEST(AudioTyres, NoSquealAtStandstill) {
  const AudioModel m = sedan(bit(Component::kSqueal));
  AudioInputs in = cruise(800, 0.0, 0.0);
  in.slip_ratio_max = 0.5;
  const auto x = steady(m, in, 0.2);
  for (float v : x) ASSERT_EQ(v, 0.0f);
}

double solo_rms_dbfs(Component c, double speed_mps, double seconds) {
  const AudioModel m = sedan(bit(c));
  AudioState s = make_state(m, 3);
  const AudioInputs in = cruise(2000, 0.3, speed_mps);
  render_for(m, s, in, 0.3);
  reset_meters(s);
  render_for(m, s, in, seconds);
  return output_rms_dbfs(s);
}

TEST(AudioTyres, RollingNoiseRisesWithSpeedAtTheConfiguredPower) {
  const AudioModel m = sedan();
  std::vector<double> l;
  for (double v : {5.0, 10.0, 20.0, 30.0}) l.push_back(solo_rms_dbfs(Component::kRolling, v, 1.0));
  for (std::size_t i = 1; i < l.size(); ++i) EXPECT_GT(l[i], l[i - 1] + 3.0);
  // power ∝ v^n: 10·n·log10(30/10) dB between 10 and 30 m/s.
  const double n_measured = (l[3] - l[1]) / (10.0 * std::log10(3.0));
  std::printf(
      "[ figures  ] rolling %.1f/%.1f/%.1f/%.1f dBFS at 5/10/20/30 m/s, exponent %.2f "
      "(config %.2f)\n",
      l[0], l[1], l[2], l[3], n_measured, m.rolling.power_exponent);
  EXPECT_NEAR(n_measured, m.rolling.power_exponent, 0.2);
  EXPECT_NEAR(solo_rms_dbfs(Component::kRolling, m.rolling.reference_speed_mps, 1.0),
              m.rolling.level_dbfs, 0.5);
}

TEST(AudioWind, WindNoiseRisesSteeplyWithSpeed) {
  const AudioModel m = sedan();
  std::vector<double> l;
  for (double v : {5.0, 10.0, 20.0, 40.0}) l.push_back(solo_rms_dbfs(Component::kWind, v, 4.0));
  for (std::size_t i = 1; i < l.size(); ++i) EXPECT_GT(l[i], l[i - 1] + 3.0);
  const double n_measured = (l[3] - l[1]) / (10.0 * std::log10(4.0));
  std::printf(
      "[ figures  ] wind %.1f/%.1f/%.1f/%.1f dBFS at 5/10/20/40 m/s, exponent %.2f "
      "(config %.2f)\n",
      l[0], l[1], l[2], l[3], n_measured, m.wind.power_exponent);
  EXPECT_NEAR(n_measured, m.wind.power_exponent, 0.4);  // gusts add spread
  EXPECT_GE(n_measured, 2.0);  // between v² and v³ in power, as specified
  EXPECT_LE(n_measured, 3.5);
  EXPECT_EQ(solo_rms_dbfs(Component::kWind, 0.0, 0.2), -200.0);  // silent at rest
}

TEST(AudioEnvironment, AmbienceFollowsTheScenarioLevel) {
  const AudioModel m = sedan(bit(Component::kEnvironment));
  auto level = [&](double env) {
    AudioState s = make_state(m, 5);
    AudioInputs in;
    in.environment_level = env;
    render_for(m, s, in, 0.3);
    reset_meters(s);
    render_for(m, s, in, 1.0);
    return output_rms_dbfs(s);
  };
  EXPECT_EQ(level(0.0), -200.0);
  EXPECT_NEAR(level(1.0), m.environment.level_dbfs, 0.5);
  EXPECT_NEAR(level(0.5), m.environment.level_dbfs - 6.02, 0.5);
}

// ---- smoothing, determinism, allocation ------------------------------------------------

// Largest sample-to-sample step within `n` samples after index `at`.
double max_step(const std::vector<float>& x, std::size_t at, std::size_t n) {
  double d = 0.0;
  for (std::size_t i = at; i < at + n && i + 1 < x.size(); ++i)
    d = std::max(d, std::abs(double(x[i + 1]) - x[i]));
  return d;
}

TEST(AudioSmoothing, AStepInLoadGlidesWithoutAJump) {
  // A gear-whine tone (pure sine) whose level steps by ×4 between two blocks: without
  // smoothing the block boundary shows a jump; with it the steps stay those of the sine.
  auto boundary_jump = [](double smoothing_s) {
    AudioModel m = sedan(bit(Component::kGearWhine));
    m.smoothing_time_s = smoothing_s;
    m.gear_whine.no_load_fraction = 0.25;
    finalize(m);
    AudioState s = make_state(m, 1);
    AudioInputs in = cruise(2000, 0.0, 10.0);
    in.gear = -1;
    std::vector<float> x = render_for(m, s, in, 0.5, 480);
    in.engine_load = 1.0;
    const std::size_t at = x.size() - 1;
    const auto y = render_for(m, s, in, 0.5, 480);
    x.insert(x.end(), y.begin(), y.end());
    const double jump = max_step(x, at, 1);
    const double steady_step = max_step(x, x.size() - 4800, 4000);  // loud steady state
    return jump / steady_step;
  };
  // 2000 rpm · 29 / 60 = 967 Hz; steady steps are ≈ 2π·967/48000 ≈ 0.13 of the amplitude.
  const double smooth = boundary_jump(0.015);
  const double hard = boundary_jump(1e-5);
  std::printf("[ figures  ] boundary step / steady step: %.2f smoothed, %.2f unsmoothed\n", smooth,
              hard);
  EXPECT_LT(smooth, 0.5);  // the boundary step is a fraction of the loud steady steps
  EXPECT_GT(hard, smooth);
}

TEST(AudioDeterminism, SameSeedSameSamplesOtherSeedOtherSamples) {
  const AudioModel m = sedan();
  AudioInputs in = cruise(3500, 0.7, 25.0);
  in.slip_angle_max_rad = 0.15;
  in.brake = 0.3;
  in.environment_level = 0.4;
  auto take = [&](std::uint64_t seed) {
    AudioState s = make_state(m, seed);
    return render_for(m, s, in, 0.5, 48);
  };
  const auto a = take(42), b = take(42), c = take(43);
  EXPECT_EQ(0, std::memcmp(a.data(), b.data(), a.size() * sizeof(float)));
  EXPECT_NE(0, std::memcmp(a.data(), c.data(), a.size() * sizeof(float)));
  // Nor does the block size, for constant inputs (targets are taken per block; the squeal's
  // narrow band follows its gliding pitch per block, so leave the tyres gripping here).
  in.slip_angle_max_rad = 0.0;
  AudioState s1 = make_state(m, 42), s2 = make_state(m, 42);
  const auto d1 = render_for(m, s1, in, 0.5, 48);
  const auto d2 = render_for(m, s2, in, 0.5, 24000);
  EXPECT_EQ(0, std::memcmp(d1.data(), d2.data(), d1.size() * sizeof(float)));
}

TEST(AudioRealtime, RenderDoesNotAllocate) {
  const AudioModel m = sedan();
  AudioState s = make_state(m, 9);
  std::vector<float> buf(480);
  AudioInputs in;
  drivesim::test::alloc_counting(true);
  for (int i = 0; i < 2000; ++i) {
    in.speed_mps = 0.02 * i;
    in.engine_speed_radps = rpm_to_radps(800.0 + 3.0 * i);
    in.engine_load = (i % 100) / 100.0;
    in.gear = 1 + (i / 400);
    in.slip_ratio_max = (i % 300) / 1000.0;
    in.slip_angle_max_rad = (i % 250) / 1000.0;
    in.brake = (i % 50) / 50.0;
    in.environment_level = 0.5;
    const std::size_t n = (i % 2) ? 48 : 480;  // 1 ms and 10 ms blocks
    render(m, s, in, std::span<float>(buf.data(), n));
  }
  drivesim::test::alloc_counting(false);
  EXPECT_EQ(drivesim::test::alloc_count(), 0u);
  EXPECT_GT(s.samples, 0u);
  EXPECT_LE(s.peak, 1.0);
}

TEST(AudioRealtime, NonFiniteInputsAreCountedAndReplaced) {
  const AudioModel m = sedan();
  AudioState s = make_state(m, 1);
  AudioInputs in = cruise(2000, 0.5, 10.0);
  in.speed_mps = std::nan("");
  in.engine_load = std::numeric_limits<double>::infinity();
  const auto x = render_for(m, s, in, 0.1);
  EXPECT_EQ(s.nonfinite_inputs, 2u * ((x.size() + 479) / 480));
  for (float v : x) ASSERT_TRUE(std::isfinite(v));
}

TEST(AudioRealtime, LimiterKeepsTheOutputInsideFullScale) {
  AudioModel m = sedan();
  m.master_gain_db = 24.0;
  finalize(m);
  AudioState s = make_state(m, 1);
  const auto x = render_for(m, s, cruise(6500, 1.0, 40.0), 0.5);
  EXPECT_GT(s.limited_samples, 0u);
  for (float v : x) ASSERT_LE(std::abs(v), 1.0f);
}

}  // namespace
}  // namespace drivesim::audio
