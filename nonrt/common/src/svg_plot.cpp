#include "drivesim/nonrt/svg_plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace drivesim::nonrt {

namespace {

constexpr const char* kColours[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e",
                                    "#9467bd", "#8c564b", "#e377c2", "#17becf"};

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f", v);
  return b;
}

std::string label(double v, double step) {
  char b[32];
  const int decimals = step >= 1 ? 0 : static_cast<int>(std::ceil(-std::log10(step) - 1e-9));
  std::snprintf(b, sizeof b, "%.*f", std::clamp(decimals, 0, 6), std::abs(v) < step * 1e-6 ? 0.0 : v);
  return b;
}



}  // namespace

double nice_tick_step(double span, int target) {
  if (!(span > 0) || !std::isfinite(span)) return 1;
  const double raw = span / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (raw <= m * mag) return m * mag;
  }
  return 10 * mag;
}

std::string render_figure(const std::string& title, const std::vector<PlotPanel>& panels,
                          double width_px) {
  constexpr double kLeft = 70, kRight = 20, kTop = 40, kPanelGap = 60, kBottom = 30;
  double total_h = kTop;
  for (const auto& p : panels) total_h += p.height_px + kPanelGap;
  total_h += kBottom;

  std::string o;
  o += "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"" + num(width_px) +
       "\" height=\"" + num(total_h) + "\" viewBox=\"0 0 " + num(width_px) + " " + num(total_h) +
       "\" font-family=\"DejaVu Sans, Helvetica, Arial, sans-serif\" font-size=\"11\">\n";
  o += "<title>" + markup_escape(title) + "</title>\n<rect width=\"100%\" height=\"100%\" fill=\"#ffffff\"/>\n";
  o += "<text x=\"" + num(width_px / 2) + "\" y=\"24\" text-anchor=\"middle\" font-size=\"15\" "
       "font-weight=\"bold\">" + markup_escape(title) + "</text>\n";

  double top = kTop + 20;
  for (const auto& p : panels) {
    const double x0 = kLeft, x1 = width_px - kRight, y0 = top, y1 = top + p.height_px;
    AxisRange rx, ry;
    for (const auto& s : p.series) {
      for (double v : s.x) rx.add(v);
      for (double v : s.y) ry.add(v);
    }
    rx.finish();
    ry.finish();
    if (p.equal_aspect) {
      // Grow the narrower range so one metre is the same length on both axes.
      const double sx = (rx.hi - rx.lo) / (x1 - x0), sy = (ry.hi - ry.lo) / (y1 - y0);
      const double s = std::max(sx, sy);
      const double cx = (rx.lo + rx.hi) / 2, cy = (ry.lo + ry.hi) / 2;
      rx.lo = cx - s * (x1 - x0) / 2;
      rx.hi = cx + s * (x1 - x0) / 2;
      ry.lo = cy - s * (y1 - y0) / 2;
      ry.hi = cy + s * (y1 - y0) / 2;
    } else {
      const double pad = 0.05 * (ry.hi - ry.lo);
      ry.lo -= pad;
      ry.hi += pad;
    }
    auto X = [&](double v) { return x0 + (x1 - x0) * (v - rx.lo) / (rx.hi - rx.lo); };
    auto Y = [&](double v) { return y1 - (y1 - y0) * (v - ry.lo) / (ry.hi - ry.lo); };

    o += "<text x=\"" + num(x0) + "\" y=\"" + num(y0 - 8) + "\" font-size=\"13\" font-weight=\"bold\">" +
         markup_escape(p.title) + "</text>\n";
    // Legend on the title line, right-aligned.
    double lx = x1;
    for (std::size_t j = p.series.size(); j-- > 0;) {
      const std::string& l = p.series[j].label;
      lx -= 12 + 6.5 * static_cast<double>(l.size()) + 22;
      o += "<line x1=\"" + num(lx) + "\" y1=\"" + num(y0 - 12) + "\" x2=\"" + num(lx + 18) +
           "\" y2=\"" + num(y0 - 12) + "\" stroke=\"" + kColours[j % 8] + "\" stroke-width=\"2\"/>\n";
      o += "<text x=\"" + num(lx + 22) + "\" y=\"" + num(y0 - 8) + "\">" + markup_escape(l) + "</text>\n";
    }
    // Grid and tick labels.
    const double xs = nice_tick_step(rx.hi - rx.lo, 10), ys = nice_tick_step(ry.hi - ry.lo, 5);
    o += "<g stroke=\"#e0e0e0\" stroke-width=\"1\">\n";
    for (double v = std::ceil(rx.lo / xs) * xs; v <= rx.hi + 1e-9 * xs; v += xs) {
      o += "<line x1=\"" + num(X(v)) + "\" y1=\"" + num(y0) + "\" x2=\"" + num(X(v)) + "\" y2=\"" +
           num(y1) + "\"/>\n";
    }
    for (double v = std::ceil(ry.lo / ys) * ys; v <= ry.hi + 1e-9 * ys; v += ys) {
      o += "<line x1=\"" + num(x0) + "\" y1=\"" + num(Y(v)) + "\" x2=\"" + num(x1) + "\" y2=\"" +
           num(Y(v)) + "\"/>\n";
    }
    o += "</g>\n<g text-anchor=\"middle\">\n";
    for (double v = std::ceil(rx.lo / xs) * xs; v <= rx.hi + 1e-9 * xs; v += xs) {
      o += "<text x=\"" + num(X(v)) + "\" y=\"" + num(y1 + 14) + "\">" + label(v, xs) + "</text>\n";
    }
    o += "</g>\n<g text-anchor=\"end\">\n";
    for (double v = std::ceil(ry.lo / ys) * ys; v <= ry.hi + 1e-9 * ys; v += ys) {
      o += "<text x=\"" + num(x0 - 5) + "\" y=\"" + num(Y(v) + 4) + "\">" + label(v, ys) + "</text>\n";
    }
    o += "</g>\n";
    o += "<text x=\"" + num((x0 + x1) / 2) + "\" y=\"" + num(y1 + 30) + "\" text-anchor=\"middle\">" +
         markup_escape(p.x_label) + "</text>\n";
    o += "<text transform=\"translate(" + num(16) + "," + num((y0 + y1) / 2) +
         ") rotate(-90)\" text-anchor=\"middle\">" + markup_escape(p.y_label) + "</text>\n";
    // Series, clipped to the panel.
    // (Appended, not "c" + …: GCC 12 warns falsely, -Wrestrict, on literal + temporary string.)
    const std::string top_text = num(top);
    std::string clip = "c";
    clip.append(top_text, 0, top_text.find('.'));
    o += "<clipPath id=\"" + clip + "\"><rect x=\"" + num(x0) + "\" y=\"" + num(y0) + "\" width=\"" +
         num(x1 - x0) + "\" height=\"" + num(y1 - y0) + "\"/></clipPath>\n";
    for (std::size_t j = 0; j < p.series.size(); ++j) {
      const auto& s = p.series[j];
      std::string d;
      bool pen = false;
      for (std::size_t i = 0; i < std::min(s.x.size(), s.y.size()); ++i) {
        if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) {
          pen = false;
          continue;
        }
        d += pen ? 'L' : 'M';
        d += num(X(s.x[i]));
        d += ',';
        d += num(Y(s.y[i]));
        pen = true;
      }
      if (d.empty()) continue;
      o += "<path clip-path=\"url(#" + clip + ")\" d=\"" + d + "\" fill=\"none\" stroke=\"" +
           kColours[j % 8] + "\" stroke-width=\"1.5\"><title>" + markup_escape(s.label) + "</title></path>\n";
    }
    o += "<rect x=\"" + num(x0) + "\" y=\"" + num(y0) + "\" width=\"" + num(x1 - x0) + "\" height=\"" +
         num(y1 - y0) + "\" fill=\"none\" stroke=\"#000000\"/>\n";
    top = y1 + kPanelGap;
  }
  o += "</svg>\n";
  return o;
}

std::string markup_escape(const std::string& s) {
  std::string o;
  o.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '&': o += "&amp;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

}  // namespace drivesim::nonrt
