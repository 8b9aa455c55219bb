#include "spectrum.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace drivesim::audio::test {

double power_at(std::span<const float> x, double f_hz) {
  const std::size_t n = x.size();
  const double w = 2.0 * std::numbers::pi * f_hz / 48000.0;
  // Rotating phasor instead of a cos/sin per sample; renormalised now and then.
  double cr = 1.0, ci = 0.0;
  const double dr = std::cos(w), di = -std::sin(w);
  double re = 0.0, im = 0.0, wsum = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double hann = 0.5 - 0.5 * std::cos(2.0 * std::numbers::pi * static_cast<double>(i) /
                                             static_cast<double>(n - 1));
    const double v = hann * static_cast<double>(x[i]);
    re += v * cr;
    im += v * ci;
    wsum += hann;
    const double nr = cr * dr - ci * di;
    ci = cr * di + ci * dr;
    cr = nr;
    if ((i & 1023) == 1023) {
      const double m = std::hypot(cr, ci);
      cr /= m;
      ci /= m;
    }
  }
  const double a = std::hypot(re, im) / wsum;  // amplitude/2 for a sine on the bin
  return a * a;
}

double band_power(std::span<const float> x, double lo_hz, double hi_hz, double step_hz) {
  double p = 0.0;
  for (double f = lo_hz; f <= hi_hz + 1e-9; f += step_hz) p += power_at(x, f);
  return p;
}

double peak_frequency(std::span<const float> x, double lo_hz, double hi_hz, double step_hz) {
  auto scan = [](std::span<const float> y, double lo, double hi, double step) {
    double best = lo, best_p = -1.0;
    for (double f = lo; f <= hi + 1e-9; f += step) {
      const double p = power_at(y, f);
      if (p > best_p) {
        best_p = p;
        best = f;
      }
    }
    return best;
  };
  // Coarse over a short piece (0.1 s: a main lobe ±20 Hz wide, so 5 Hz steps cannot miss a
  // line), then fine over the whole signal around the coarse peak.
  const std::size_t piece = std::min<std::size_t>(x.size(), 4800);
  const double coarse = scan(x.first(piece), lo_hz, hi_hz, 5.0);
  return scan(x, std::max(lo_hz, coarse - 15.0), std::min(hi_hz, coarse + 15.0), step_hz);
}

double db(double power) { return 10.0 * std::log10(std::max(power, 1e-30)); }

}  // namespace drivesim::audio::test
