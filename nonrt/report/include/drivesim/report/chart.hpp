#pragma once
// SVG charts for the run summary (not rt-safe): one chart per <svg>, meant to be inlined in an
// HTML page; min/max decimation so a 10-minute 1 kHz run draws a few thousand points per curve
// without losing a peak.

#include <cstddef>
#include <string>
#include <vector>

namespace drivesim::report {

// Streaming min/max decimation of one signal over time. Each bucket keeps its minimum and its
// maximum with their times; when the buckets reach 2·capacity, neighbours are merged pairwise (the
// bucket span doubles), so memory stays O(capacity) for any run length and the drawn curve
// (both extremes of every bucket, in time order) still reaches every peak.
class Envelope {
 public:
  explicit Envelope(std::size_t capacity = 400) : cap_(capacity) {}
  void add(double t, double v);  // non-finite values are skipped
  // The points to draw: per bucket the min and the max in time order.
  void points(std::vector<double>& x, std::vector<double>& y) const;
  bool empty() const noexcept { return b_.empty(); }
  std::size_t samples() const noexcept { return n_; }

 private:
  struct Bucket {
    double t_min, v_min, t_max, v_max;
    std::size_t n;
  };
  std::size_t cap_, per_ = 1, n_ = 0;
  std::vector<Bucket> b_;
};

// Streaming decimation of a path (x, y): every k-th point, k doubling as the run grows.
class PathDecimator {
 public:
  explicit PathDecimator(std::size_t capacity = 1500) : cap_(capacity) {}
  void add(double x, double y);
  const std::vector<double>& x() const noexcept { return x_; }
  const std::vector<double>& y() const noexcept { return y_; }

 private:
  std::size_t cap_, per_ = 1, seen_ = 0;
  std::vector<double> x_, y_;
};

struct ChartSeries {
  std::string label;   // "" = not in the legend
  std::string colour;  // CSS colour
  std::vector<double> x, y;
  bool dashed = false;
  bool step = false;  // draw as a staircase (states, histograms)
  double width_px = 1.4;
};

struct LegendItem {
  std::string label, colour;
  bool dashed = false;
};

struct ChartMarker {  // a vertical line at x, labelled
  double x;
  std::string label;
  std::string colour = "#444444";
};

struct Chart {
  std::string title, x_label, y_label;
  std::vector<ChartSeries> series;
  std::vector<ChartMarker> markers;
  std::vector<LegendItem> legend;         // empty: one entry per labelled series
  std::vector<std::string> y_categories;  // y = 0, 1, … named (a state axis)
  bool equal_aspect = false;              // same scale on both axes (a path in the plane)
  bool log_y = false;                     // decades; values ≤ 0 sit on the floor
  double width_px = 570, height_px = 250;
};

// A series colour from a fixed palette (colour-blind-friendly Tableau 10).
const char* palette(std::size_t i);

// One chart as an <svg> element; `id` makes the clip path's id unique on the page.
std::string render_chart(const Chart& c, const std::string& id);

std::string html_escape(const std::string& s);

}  // namespace drivesim::report
