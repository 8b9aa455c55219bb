#pragma once
// Small SVG line charts for reports (not rt-safe): a figure of stacked panels, each with its own
// axes, nice ticks, any number of series and a legend. Self-contained SVG 1.1 text.

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace drivesim::nonrt {

struct PlotSeries {
  std::string label;
  std::vector<double> x, y;
};

struct PlotPanel {
  std::string title;
  std::string x_label, y_label;
  std::vector<PlotSeries> series;
  bool equal_aspect = false;  // same scale on both axes (a path in the plane)
  double height_px = 220;
};

// Renders the panels one below the other, `width_px` wide.
std::string render_figure(const std::string& title, const std::vector<PlotPanel>& panels,
                          double width_px = 960);

// A "nice" tick step (1, 2 or 5 × 10^k) giving about `target` intervals over `span`.
double nice_tick_step(double span, int target);

// An axis's extent: the smallest and largest finite values added; finish() makes an empty one
// [0, 1] and widens a flat one, so that every axis has a span to draw.
struct AxisRange {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  void add(double v) {
    if (!std::isfinite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  void finish() {
    if (!(lo <= hi)) lo = 0, hi = 1;
    if (hi - lo < 1e-12) {
      const double pad = std::max(std::abs(lo) * 0.05, 0.5);
      lo -= pad;
      hi += pad;
    }
  }
};

// Text for SVG and HTML: <, >, & and " as entities.
std::string markup_escape(const std::string& s);

}  // namespace drivesim::nonrt
