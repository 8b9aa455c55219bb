#pragma once
// Spectral measurements for the audio tests: a Hann-windowed DFT evaluated at chosen
// frequencies (no FFT library needed; the tests look at a few hundred bins at most).

#include <span>
#include <vector>

namespace drivesim::audio::test {

// |X(f)|² of the Hann-windowed signal at f_hz (sampled at 48 kHz), normalised so that a sine
// of amplitude A at f gives ≈ (A/2)² regardless of the length.
double power_at(std::span<const float> x, double f_hz);
// Σ power_at over [lo_hz, hi_hz] in steps of step_hz.
double band_power(std::span<const float> x, double lo_hz, double hi_hz, double step_hz);
// The frequency in [lo_hz, hi_hz] (steps of step_hz) with the largest power.
double peak_frequency(std::span<const float> x, double lo_hz, double hi_hz, double step_hz);
double db(double power);  // 10·log10

}  // namespace drivesim::audio::test
