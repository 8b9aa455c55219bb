#include "drivesim/report/chart.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "drivesim/nonrt/svg_plot.hpp"

namespace drivesim::report {

namespace {

std::string f1(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f", v);
  return b;
}

std::string tick_label(double v, double step) {
  char b[32];
  const int decimals = step >= 1 ? 0 : static_cast<int>(std::ceil(-std::log10(step) - 1e-9));
  std::snprintf(b, sizeof b, "%.*f", std::clamp(decimals, 0, 6),
                std::abs(v) < step * 1e-6 ? 0.0 : v);
  return b;
}


}  // namespace

void Envelope::add(double t, double v) {
  if (!std::isfinite(t) || !std::isfinite(v)) return;
  ++n_;
  if (!b_.empty() && b_.back().n < per_) {
    Bucket& b = b_.back();
    if (v < b.v_min) b.v_min = v, b.t_min = t;
    if (v > b.v_max) b.v_max = v, b.t_max = t;
    ++b.n;
    return;
  }
  if (b_.size() >= 2 * cap_) {
    // Merge neighbours: the span doubles, both extremes of the pair survive.
    std::size_t j = 0;
    for (std::size_t i = 0; i + 1 < b_.size(); i += 2, ++j) {
      Bucket m = b_[i];
      const Bucket& o = b_[i + 1];
      if (o.v_min < m.v_min) m.v_min = o.v_min, m.t_min = o.t_min;
      if (o.v_max > m.v_max) m.v_max = o.v_max, m.t_max = o.t_max;
      m.n += o.n;
      b_[j] = m;
    }
    b_.resize(j);
    per_ *= 2;
  }
  b_.push_back({t, v, t, v, 1});
}

void Envelope::points(std::vector<double>& x, std::vector<double>& y) const {
  x.clear();
  y.clear();
  x.reserve(2 * b_.size());
  y.reserve(2 * b_.size());
  for (const Bucket& b : b_) {
    if (b.n == 1 || (b.t_min == b.t_max)) {
      x.push_back(b.t_min);
      y.push_back(b.v_min);
      if (b.v_max != b.v_min) {
        x.push_back(b.t_max);
        y.push_back(b.v_max);
      }
    } else if (b.t_min < b.t_max) {
      x.insert(x.end(), {b.t_min, b.t_max});
      y.insert(y.end(), {b.v_min, b.v_max});
    } else {
      x.insert(x.end(), {b.t_max, b.t_min});
      y.insert(y.end(), {b.v_max, b.v_min});
    }
  }
}

void PathDecimator::add(double x, double y) {
  if (!std::isfinite(x) || !std::isfinite(y)) return;
  if (seen_++ % per_ != 0) return;
  x_.push_back(x);
  y_.push_back(y);
  if (x_.size() >= 2 * cap_) {
    std::size_t j = 0;
    for (std::size_t i = 0; i < x_.size(); i += 2, ++j) x_[j] = x_[i], y_[j] = y_[i];
    x_.resize(j);
    y_.resize(j);
    per_ *= 2;
    seen_ = 1;  // the last kept point starts the new stride
  }
}

const char* palette(std::size_t i) {
  static constexpr const char* kColours[] = {"#4e79a7", "#e15759", "#59a14f", "#f28e2b", "#b07aa1",
                                             "#76b7b2", "#edc948", "#9c755f", "#ff9da7", "#bab0ac"};
  return kColours[i % 10];
}

std::string html_escape(const std::string& s) { return nonrt::markup_escape(s); }

std::string render_chart(const Chart& c, const std::string& id) {
  std::vector<LegendItem> legend = c.legend;
  if (legend.empty()) {
    for (const auto& s : c.series)
      if (!s.label.empty()) legend.push_back({s.label, s.colour, s.dashed});
    if (legend.size() == 1) legend.clear();  // one curve: the title and the axis say it
  }
  // Room for named categories on the y axis.
  std::size_t longest = 0;
  for (const auto& n : c.y_categories) longest = std::max(longest, n.size());
  const double W = c.width_px, kRight = 14, kBottom = 42;
  const double kLeft = std::max(64.0, 30 + 6.6 * static_cast<double>(longest));
  // Legend rows under the title, wrapped to the width.
  std::vector<std::vector<std::pair<double, const LegendItem*>>> rows(1);
  double lx = kLeft;
  for (const auto& l : legend) {
    const double w = 26 + 6.4 * static_cast<double>(l.label.size()) + 14;
    if (lx + w > W - kRight && !rows.back().empty()) {
      rows.emplace_back();
      lx = kLeft;
    }
    rows.back().push_back({lx, &l});
    lx += w;
  }
  // One legend row is always reserved, so charts side by side line up.
  const double top = 26 + 16.0 * static_cast<double>(rows.size()) + 6;
  const double H = c.height_px + top + kBottom;
  const double x0 = kLeft, x1 = W - kRight, y0 = top, y1 = top + c.height_px;

  nonrt::AxisRange rx, ry;
  for (const auto& s : c.series) {
    for (double v : s.x) rx.add(v);
    for (double v : s.y) ry.add(c.log_y ? (v > 0 ? std::log10(v) : std::nan("")) : v);
  }
  for (const auto& m : c.markers) rx.add(m.x);
  if (c.log_y) {
    ry.lo = std::floor(std::isfinite(ry.lo) ? std::min(ry.lo, 0.0) : 0.0);
    ry.hi = std::ceil(std::isfinite(ry.hi) ? ry.hi : 1.0);
    if (ry.hi <= ry.lo) ry.hi = ry.lo + 1;
  }
  if (!c.y_categories.empty()) {
    ry.lo = -0.5;
    ry.hi = static_cast<double>(c.y_categories.size()) - 0.5;
  }
  // A time axis that starts just after 0 (the first tick) starts at 0.
  if (!c.equal_aspect && rx.lo > 0 && rx.lo < 0.02 * (rx.hi - rx.lo)) rx.lo = 0;
  rx.finish();
  ry.finish();
  if (c.equal_aspect) {
    const double sx = (rx.hi - rx.lo) / (x1 - x0), sy = (ry.hi - ry.lo) / (y1 - y0);
    const double s = std::max(sx, sy) * 1.04;
    const double cx = (rx.lo + rx.hi) / 2, cy = (ry.lo + ry.hi) / 2;
    rx.lo = cx - s * (x1 - x0) / 2, rx.hi = cx + s * (x1 - x0) / 2;
    ry.lo = cy - s * (y1 - y0) / 2, ry.hi = cy + s * (y1 - y0) / 2;
  } else if (!c.log_y && c.y_categories.empty()) {
    const double pad = 0.06 * (ry.hi - ry.lo);
    ry.lo -= pad;
    ry.hi += pad;
  }
  auto X = [&](double v) { return x0 + (x1 - x0) * (v - rx.lo) / (rx.hi - rx.lo); };
  auto Y = [&](double v) {
    if (c.log_y) v = v > 0 ? std::log10(v) : ry.lo;
    return y1 - (y1 - y0) * (v - ry.lo) / (ry.hi - ry.lo);
  };

  std::string o;
  o.reserve(4096);
  o += "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"chart\" width=\"" + f1(W) +
       "\" height=\"" + f1(H) + "\" viewBox=\"0 0 " + f1(W) + " " + f1(H) + "\" role=\"img\">";
  o += "<title>" + html_escape(c.title) + "</title>";
  o += "<text x=\"" + f1(x0) + "\" y=\"17\" class=\"ct\">" + html_escape(c.title) + "</text>";
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const double ly = 26 + 16.0 * static_cast<double>(r) + 8;
    for (const auto& [px, l] : rows[r]) {
      o += "<line x1=\"" + f1(px) + "\" y1=\"" + f1(ly - 4) + "\" x2=\"" + f1(px + 20) +
           "\" y2=\"" + f1(ly - 4) + "\" stroke=\"" + l->colour + "\" stroke-width=\"2.5\"" +
           (l->dashed ? " stroke-dasharray=\"5 3\"" : "") + "/>";
      o += "<text x=\"" + f1(px + 25) + "\" y=\"" + f1(ly) + "\" class=\"lg\">" +
           html_escape(l->label) + "</text>";
    }
  }
  // Grid and tick labels.
  std::string grid, xl, yl;
  const double xs = nonrt::nice_tick_step(rx.hi - rx.lo, 8);
  for (double v = std::ceil(rx.lo / xs) * xs; v <= rx.hi + 1e-9 * xs; v += xs) {
    grid += "M";
    grid += f1(X(v)) + "," + f1(y0) + "V" + f1(y1);
    xl += "<text x=\"" + f1(X(v)) + "\" y=\"" + f1(y1 + 14) + "\">" + tick_label(v, xs) + "</text>";
  }
  if (!c.y_categories.empty()) {
    for (std::size_t k = 0; k < c.y_categories.size(); ++k) {
      const double v = static_cast<double>(k);
      grid += "M";
      grid += f1(x0) + "," + f1(Y(v)) + "H" + f1(x1);
      yl += "<text x=\"" + f1(x0 - 5) + "\" y=\"" + f1(Y(v) + 4) + "\">" +
            html_escape(c.y_categories[k]) + "</text>";
    }
  } else if (c.log_y) {
    for (double d = ry.lo; d <= ry.hi + 1e-9; d += 1) {
      const double v = std::pow(10.0, d);
      grid += "M";
      grid += f1(x0) + "," + f1(Y(v)) + "H" + f1(x1);
      char b[32];
      std::snprintf(b, sizeof b, d < 4 ? "%.0f" : "1e%.0f", d < 4 ? v : d);
      yl += "<text x=\"" + f1(x0 - 5) + "\" y=\"" + f1(Y(v) + 4) + "\">" + b + "</text>";
    }
  } else {
    const double ys = nonrt::nice_tick_step(ry.hi - ry.lo, 5);
    for (double v = std::ceil(ry.lo / ys) * ys; v <= ry.hi + 1e-9 * ys; v += ys) {
      grid += "M";
      grid += f1(x0) + "," + f1(Y(v)) + "H" + f1(x1);
      yl += "<text x=\"" + f1(x0 - 5) + "\" y=\"" + f1(Y(v) + 4) + "\">" + tick_label(v, ys) +
            "</text>";
    }
  }
  o += "<path d=\"" + grid + "\" class=\"grid\"/>";
  o += "<g class=\"xt\">" + xl + "</g><g class=\"yt\">" + yl + "</g>";
  o += "<text x=\"" + f1((x0 + x1) / 2) + "\" y=\"" + f1(y1 + 32) + "\" class=\"al\">" +
       html_escape(c.x_label) + "</text>";
  o += "<text transform=\"translate(13," + f1((y0 + y1) / 2) + ") rotate(-90)\" class=\"al\">" +
       html_escape(c.y_label) + "</text>";
  std::string clip = "clip-";
  clip += id;
  o += "<clipPath id=\"" + clip + "\"><rect x=\"" + f1(x0) + "\" y=\"" + f1(y0) + "\" width=\"" +
       f1(x1 - x0) + "\" height=\"" + f1(y1 - y0) + "\"/></clipPath>";
  o += "<g clip-path=\"url(#" + clip + ")\">";
  for (const auto& s : c.series) {
    std::string d;
    d.reserve(s.x.size() * 14);
    bool pen = false;
    double prev_y = 0;
    for (std::size_t i = 0; i < std::min(s.x.size(), s.y.size()); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) {
        pen = false;
        continue;
      }
      const std::string px = f1(X(s.x[i])), py = f1(Y(s.y[i]));
      if (pen && s.step) d.append("L").append(px).append(",").append(f1(Y(prev_y)));
      d.append(pen ? "L" : "M").append(px).append(",").append(py);
      prev_y = s.y[i];
      pen = true;
    }
    if (d.empty()) continue;
    o += "<path d=\"" + d + "\" fill=\"none\" stroke=\"" + s.colour + "\" stroke-width=\"" +
         f1(s.width_px) + "\" stroke-linejoin=\"round\"" +
         (s.dashed ? " stroke-dasharray=\"5 3\"" : "") + "/>";
  }
  double last_label_x = -1e9, label_dy = 0;
  for (const auto& m : c.markers) {
    // Labels of markers close together are stacked, not overprinted.
    label_dy = std::abs(X(m.x) - last_label_x) < 90 ? label_dy + 14 : 0;
    last_label_x = X(m.x);
    o += "<line x1=\"" + f1(X(m.x)) + "\" y1=\"" + f1(y0) + "\" x2=\"" + f1(X(m.x)) + "\" y2=\"" +
         f1(y1) + "\" stroke=\"" + m.colour + "\" stroke-width=\"1.2\" stroke-dasharray=\"4 3\"/>";
    o += "<text x=\"" + f1(X(m.x) + 4) + "\" y=\"" + f1(y0 + 12 + label_dy) +
         "\" class=\"mk\" fill=\"" + m.colour + "\">" + html_escape(m.label) + "</text>";
  }
  o += "</g><rect x=\"" + f1(x0) + "\" y=\"" + f1(y0) + "\" width=\"" + f1(x1 - x0) +
       "\" height=\"" + f1(y1 - y0) + "\" class=\"frame\"/></svg>\n";
  return o;
}

}  // namespace drivesim::report
