// `drivesim plot`: a telemetry CSV (from `drivesim record` or drivesim offline) as an SVG figure:
// the path in the plane, speed, steering and yaw rate, specific force at the head, pedals, the
// motion platform (when the run had one), loop timing.

#include <getopt.h>

#include <algorithm>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "drivesim/nonrt/svg_plot.hpp"

namespace drivesim::cli {

namespace {

constexpr const char* kUsage = R"(usage: drivesim plot TELEMETRY.csv [--out FILE.svg] [--title TEXT]

Draws a telemetry CSV (written by `drivesim record`, `drivesim offline` or `drivesim-core
--stepped --telemetry-csv`) as an SVG figure: the path in the earth frame (equal scales),
speed, steering and yaw rate, the specific force at the driver's head, pedals, the motion
platform's position and its lateral cue against the vehicle's (when the run had a platform), and
the loop's wake-up latency. Long runs are decimated to
at most 4000 points per curve for drawing. Default output: the CSV's name with .svg.
)";

struct Table {
  std::vector<std::string> names;
  std::vector<std::vector<double>> cols;
  const std::vector<double>* col(const std::string& n) const {
    for (std::size_t i = 0; i < names.size(); ++i) {
      if (names[i] == n) return &cols[i];
    }
    return nullptr;
  }
};

Table read_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot read: " + std::strerror(errno));
  Table t;
  std::string line;
  if (!std::getline(in, line)) throw std::runtime_error(path + ": empty file");
  std::stringstream hs(line);
  for (std::string c; std::getline(hs, c, ',');) t.names.push_back(c);
  t.cols.resize(t.names.size());
  std::size_t lineno = 1;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty() || line[0] == '#') continue;
    std::stringstream ls(line);
    std::size_t i = 0;
    for (std::string c; std::getline(ls, c, ','); ++i) {
      if (i >= t.cols.size()) {
        throw std::runtime_error(path + ":" + std::to_string(lineno) + ": more cells than the " +
                                 std::to_string(t.names.size()) + " header columns");
      }
      char* end = nullptr;
      const double v = std::strtod(c.c_str(), &end);
      if (end == c.c_str()) {
        throw std::runtime_error(path + ":" + std::to_string(lineno) + ": column '" + t.names[i] +
                                 "': '" + c + "' is not a number");
      }
      t.cols[i].push_back(v);
    }
    if (i != t.cols.size()) {
      throw std::runtime_error(path + ":" + std::to_string(lineno) + ": " + std::to_string(i) +
                               " cells, the header has " + std::to_string(t.names.size()));
    }
  }
  if (t.cols.empty() || t.cols[0].empty()) throw std::runtime_error(path + ": no data rows");
  return t;
}

std::vector<double> decimate(const std::vector<double>& v, std::size_t step, double scale = 1) {
  std::vector<double> o;
  o.reserve(v.size() / step + 1);
  for (std::size_t i = 0; i < v.size(); i += step) o.push_back(v[i] * scale);
  return o;
}

// Largest value in each window, so decimation never hides a latency spike.
std::vector<double> decimate_max(const std::vector<double>& v, std::size_t step) {
  std::vector<double> o;
  o.reserve(v.size() / step + 1);
  for (std::size_t i = 0; i < v.size(); i += step) {
    double m = v[i];
    for (std::size_t k = i; k < std::min(v.size(), i + step); ++k) m = std::max(m, v[k]);
    o.push_back(m);
  }
  return o;
}

}  // namespace

int plot_main(int argc, char** argv) {
  enum { kOut = 256, kTitle };
  static const option longopts[] = {{"out", required_argument, nullptr, kOut},
                                    {"title", required_argument, nullptr, kTitle},
                                    {"help", no_argument, nullptr, 'h'},
                                    {nullptr, 0, nullptr, 0}};
  std::string out, title;
  optind = 1;
  opterr = 0;
  int c;
  while ((c = getopt_long(argc, argv, ":h", longopts, nullptr)) != -1) {
    switch (c) {
      case kOut: out = optarg; break;
      case kTitle: title = optarg; break;
      case 'h': std::cout << kUsage; return 0;
      case ':': return usage_error("plot", std::string("option ") + argv[optind - 1] + " needs a value");
      default: return usage_error("plot", std::string("unknown option ") + argv[optind - 1]);
    }
  }
  if (optind != argc - 1) return usage_error("plot", "expected exactly one TELEMETRY.csv");
  const std::string csv = argv[optind];
  if (out.empty()) {
    out = csv;
    const auto dot = out.rfind(".csv");
    out = (dot != std::string::npos && dot + 4 == out.size() ? out.substr(0, dot) : out) + ".svg";
  }
  if (title.empty()) title = "Telemetry: " + csv.substr(csv.rfind('/') + 1);
  try {
    const Table t = read_csv(csv);
    const char* required[] = {"t_s", "x_m", "y_m", "vx_mps", "yaw_rate_radps", "ax_mps2",
                              "ay_mps2", "steer_wheel_rad", "throttle", "brake"};
    for (const char* r : required) {
      if (!t.col(r)) throw std::runtime_error(csv + ": no column '" + r + "' in the header");
    }
    const std::size_t n = t.cols[0].size();
    const std::size_t step = std::max<std::size_t>(1, (n + 3999) / 4000);
    const auto time = decimate(*t.col("t_s"), step);
    auto series = [&](const char* label, const char* col, double scale = 1) {
      return nonrt::PlotSeries{label, time, decimate(*t.col(col), step, scale)};
    };
    std::vector<nonrt::PlotPanel> panels;
    nonrt::PlotPanel path{"Path (earth frame)", "X [m]", "Y [m]", {}, true, 260};
    path.series.push_back({"CG path", decimate(*t.col("x_m"), step), decimate(*t.col("y_m"), step)});
    panels.push_back(path);
    panels.push_back({"Speed", "t [s]", "[m/s]", {series("vx", "vx_mps")}, false, 160});
    panels.push_back({"Steering and yaw rate", "t [s]", "[deg], [deg/s]",
                      {series("steering wheel [deg]", "steer_wheel_rad", 180 / M_PI),
                       series("yaw rate [deg/s]", "yaw_rate_radps", 180 / M_PI)},
                      false, 180});
    panels.push_back({"Specific force at the driver's head (vehicle frame)", "t [s]", "[m/s²]",
                      {series("fx", "ax_mps2"), series("fy", "ay_mps2")}, false, 180});
    panels.push_back({"Pedals", "t [s]", "[0 … 1]",
                      {series("throttle", "throttle"), series("brake", "brake")}, false, 140});
    // The motion platform, when the run had one (its struts have a length).
    const std::vector<double>* strut = t.col("len_meas_1_m");
    const bool platform = strut && t.col("plat_x_m") && t.col("plat_y_m") && t.col("plat_z_m") &&
                          t.col("plat_fy_mps2") &&
                          std::any_of(strut->begin(), strut->end(), [](double v) { return v != 0; });
    if (platform) {
      panels.push_back({"Motion platform position (from neutral)", "t [s]", "[m]",
                        {series("x", "plat_x_m"), series("y", "plat_y_m"), series("z", "plat_z_m")},
                        false, 160});
      panels.push_back({"Lateral cue: vehicle vs platform specific force", "t [s]", "[m/s²]",
                        {series("vehicle (head)", "ay_mps2"), series("platform", "plat_fy_mps2")},
                        false, 160});
    }
    if (t.col("wake_latency_us") && t.col("compute_us")) {
      panels.push_back({"Loop timing", "t [s]", "[µs]",
                        {{"wake-up latency (max per point)", time,
                          decimate_max(*t.col("wake_latency_us"), step)},
                         {"compute (max per point)", time, decimate_max(*t.col("compute_us"), step)}},
                        false, 140});
    }
    const std::string svg = nonrt::render_figure(title, panels);
    std::ofstream f(out);
    f << svg;
    f.close();
    if (!f) throw std::runtime_error(out + ": cannot write: " + std::strerror(errno));
    std::cerr << "drivesim plot: " << n << " rows → " << out << "\n";
  } catch (const std::exception& e) {
    std::cerr << "drivesim plot: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

}  // namespace drivesim::cli
