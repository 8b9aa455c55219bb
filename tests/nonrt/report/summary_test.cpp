// drivesim summary (nonrt/report): the page from a real `drivesim offline` run (CSV and MCAP),
// from synthetic folders (a DAQ take-over with its homing trace, a latency histogram, frames and
// audio; a 10-minute 1 kHz run), the figures recomputed here from the CSV, the sections present
// or omitted with their notes, the page's well-formedness and size, and bad input.

#include "drivesim/report/summary.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "drivesim/latency/report.hpp"
#include "drivesim/report/chart.hpp"

namespace fs = std::filesystem;
using drivesim::report::build_summary;
using drivesim::report::Summary;
using drivesim::report::SummaryOptions;

namespace {

const fs::path kBin = DRIVESIM_BIN_DIR;
const fs::path kSrc = DRIVESIM_SOURCE_DIR;

SummaryOptions opts(const fs::path& dir) {
  SummaryOptions o;
  o.dir = dir;
  return o;
}

fs::path fresh_dir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("drivesim-report-test-" + std::to_string(getpid()) + "-" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

int run(const std::string& cmd, std::string* out = nullptr) {
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return -1;
  std::string o;
  char b[4096];
  while (std::size_t n = fread(b, 1, sizeof b, p)) o.append(b, n);
  const int st = pclose(p);
  if (out) *out = o;
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

// The CSV read here with its own parser (std::stod), by column name.
struct Csv {
  std::vector<std::string> names;
  std::vector<std::vector<double>> cols;
  const std::vector<double>& operator[](const std::string& n) const {
    for (std::size_t i = 0; i < names.size(); ++i)
      if (names[i] == n) return cols[i];
    throw std::runtime_error("no column " + n);
  }
};

Csv read_csv(const fs::path& p) {
  std::ifstream in(p);
  Csv c;
  std::string line;
  std::getline(in, line);
  std::stringstream hs(line);
  for (std::string s; std::getline(hs, s, ',');) c.names.push_back(s);
  c.cols.resize(c.names.size());
  while (std::getline(in, line)) {
    std::stringstream ls(line);
    std::size_t i = 0;
    for (std::string s; std::getline(ls, s, ','); ++i) c.cols[i].push_back(std::stod(s));
  }
  return c;
}

// Tags balanced (void elements self-closed), comments and the style block skipped.
std::string tag_balance_error(const std::string& h) {
  std::vector<std::string> stack;
  std::size_t i = 0;
  while ((i = h.find('<', i)) != std::string::npos) {
    if (h.compare(i, 4, "<!--") == 0) {
      i = h.find("-->", i);
      continue;
    }
    if (h.compare(i, 2, "<!") == 0) {
      i = h.find('>', i);
      continue;
    }
    const std::size_t e = h.find('>', i);
    if (e == std::string::npos) return "unterminated tag at " + std::to_string(i);
    std::string tag = h.substr(i + 1, e - i - 1);
    i = e + 1;
    if (tag.empty()) return "empty tag";
    if (tag.back() == '/') continue;  // self-closed
    if (tag[0] == '/') {
      const std::string name = tag.substr(1);
      if (stack.empty() || stack.back() != name)
        return "</" + name + "> closes <" + (stack.empty() ? "nothing" : stack.back()) + ">";
      stack.pop_back();
      continue;
    }
    const std::string name = tag.substr(0, tag.find_first_of(" \n\t"));
    if (name == "style") {
      i = h.find("</style>", i);
      if (i == std::string::npos) return "unterminated <style>";
      i += 8;
      continue;
    }
    stack.push_back(name);
  }
  return stack.empty() ? "" : "unclosed <" + stack.back() + ">";
}

void expect_well_formed(const Summary& s, const fs::path& dir) {
  EXPECT_EQ(tag_balance_error(s.html), "");
  EXPECT_EQ(s.html.find("<script"), std::string::npos) << "the page needs no script";
  EXPECT_EQ(s.html.find("http://"), s.html.find("http://www.w3.org/2000/svg"))
      << "no external resource (only the SVG namespace)";
  EXPECT_EQ(s.html.find("https://"), std::string::npos);
  EXPECT_LT(s.html.size(), 2u << 20) << "the page stays under 2 MB";
  const fs::path f = dir / "summary-check.html";
  std::ofstream(f) << s.html;
  if (run("command -v xmllint >/dev/null") == 0) {
    std::string out;
    EXPECT_EQ(run("xmllint --noout " + f.string(), &out), 0) << out;
  } else {
    std::cout << "[ note ] xmllint not installed (Debian libxml2-utils): tag balance only\n";
  }
  fs::remove(f);
}

double max_of(const std::vector<double>& v) { return *std::max_element(v.begin(), v.end()); }
double max_abs(const std::vector<double>& v) {
  double m = 0;
  for (double x : v) m = std::max(m, std::abs(x));
  return m;
}

bool has_section(const Summary& s, const std::string& id) {
  return std::find(s.sections.begin(), s.sections.end(), id) != s.sections.end() &&
         s.html.find("<section id=\"" + id + "\">") != std::string::npos;
}

// ---- a real offline run ---------------------------------------------------------------------

class OfflineRun : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fresh_dir("offline");
    std::string out;
    const std::string cmd = (kBin / "drivesim").string() + " offline --config " +
                            (kSrc / "config/rig.toml").string() + " --scenario " +
                            (kSrc / "config/scenarios/iso3888-1-double-lane-change.toml").string() +
                            " --out " + dir_.string() + " --mcap -q";
    status_ = run(cmd, &out);
    if (status_ != 0) std::cerr << cmd << "\n" << out;
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  void SetUp() override {
    if (!fs::exists(kBin / "drivesim")) GTEST_SKIP() << "drivesim not built";
    ASSERT_EQ(status_, 0) << "drivesim offline failed";
  }
  static inline fs::path dir_;
  static inline int status_ = -1;
};

TEST_F(OfflineRun, FiguresMatchTheCsvAndSectionsArePresentOrNoted) {
  const auto t0 = std::chrono::steady_clock::now();
  const Summary s = build_summary(opts(dir_));
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const Csv c = read_csv(dir_ / "telemetry.csv");
  std::cout << "[ figure ] " << s.rows << " rows summarised in " << wall * 1e3 << " ms, page "
            << s.html.size() / 1024 << " kB\n";
  ASSERT_EQ(s.rows, c["t_s"].size());
  EXPECT_EQ(s.telemetry_source, (dir_ / "telemetry.csv").string());
  const auto& F = s.figures;
  EXPECT_DOUBLE_EQ(F.at("duration_s"), c["t_s"].back() - c["t_s"].front());
  EXPECT_DOUBLE_EQ(F.at("max_speed_mps"), max_of(c["speed_mps"]));
  EXPECT_DOUBLE_EQ(F.at("max_abs_ay_head_mps2"), max_abs(c["ay_mps2"]));
  EXPECT_DOUBLE_EQ(F.at("max_abs_ax_head_mps2"), max_abs(c["ax_mps2"]));
  EXPECT_DOUBLE_EQ(F.at("distance_m"), c["distance_m"].back());
  // Strut tracking: RMS over all rows and the six struts of measured − commanded.
  double se = 0, me = 0;
  for (int i = 1; i <= 6; ++i) {
    const auto& cmd = c["len_cmd_" + std::to_string(i) + "_m"];
    const auto& meas = c["len_meas_" + std::to_string(i) + "_m"];
    for (std::size_t k = 0; k < cmd.size(); ++k) {
      se += (meas[k] - cmd[k]) * (meas[k] - cmd[k]);
      me = std::max(me, std::abs(meas[k] - cmd[k]));
    }
  }
  EXPECT_NEAR(F.at("strut_tracking_rms_m"), std::sqrt(se / (6.0 * static_cast<double>(s.rows))),
              1e-12);
  EXPECT_DOUBLE_EQ(F.at("strut_tracking_max_m"), me);
  // Cueing, lateral: RMSE and Pearson's r of platform vs vehicle specific force.
  const auto& fv = c["ay_mps2"];
  const auto& fp = c["plat_fy_mps2"];
  double e2 = 0, mv = 0, mp = 0;
  const double n = static_cast<double>(fv.size());
  for (std::size_t k = 0; k < fv.size(); ++k)
    e2 += (fp[k] - fv[k]) * (fp[k] - fv[k]), mv += fv[k], mp += fp[k];
  mv /= n, mp /= n;
  double sxy = 0, sxx = 0, syy = 0;
  for (std::size_t k = 0; k < fv.size(); ++k) {
    sxy += (fv[k] - mv) * (fp[k] - mp), sxx += (fv[k] - mv) * (fv[k] - mv),
        syy += (fp[k] - mp) * (fp[k] - mp);
  }
  EXPECT_NEAR(F.at("cueing_rmse_y_mps2"), std::sqrt(e2 / n), 1e-9);
  EXPECT_NEAR(F.at("cueing_corr_y"), sxy / std::sqrt(sxx * syy), 1e-9);
  double run_s = 0;
  for (std::size_t k = 1; k < c["t_s"].size(); ++k)
    if (c["motion_state"][k] == 4) run_s += c["t_s"][k] - c["t_s"][k - 1];
  EXPECT_NEAR(F.at("time_in_run_s"), run_s, 1e-9);
  EXPECT_EQ(F.at("ticks_lost"), 0);
  // The page: what ran and the result, every telemetry section; the rest noted, not invented.
  EXPECT_NE(s.html.find("ISO 3888-1 double lane change"), std::string::npos);
  EXPECT_NE(s.html.find("class=\"result ok\""), std::string::npos);
  // The recording beside the CSV gives what ran (its metadata; the data comes from the CSV).
  EXPECT_NE(s.html.find("recording completed"), std::string::npos);
  EXPECT_NE(s.html.find("Completed"), std::string::npos);
  for (const char* id :
       {"figures", "path", "vehicle", "cueing", "pose", "struts", "supervisor", "files"})
    EXPECT_TRUE(has_section(s, id)) << id;
  for (const char* id : {"latency", "homing", "frames", "audio"}) {
    EXPECT_FALSE(has_section(s, id)) << id;
    ASSERT_TRUE(s.omitted.count(id)) << id;
    EXPECT_NE(s.html.find("<li id=\"missing-" + std::string(id) + "\">"), std::string::npos);
  }
  EXPECT_NE(s.omitted.at("latency").find("stepped time"), std::string::npos);
  EXPECT_NE(s.html.find("road edges"), std::string::npos) << "the scenario's road is drawn";
  EXPECT_NE(s.html.find("ISO 3888 gates"), std::string::npos);
  char speed[64];
  std::snprintf(speed, sizeof speed, "%.2f m/s", max_of(c["speed_mps"]));
  EXPECT_NE(s.html.find("data-key=\"max_speed_mps\"><div class=\"v\">" + std::string(speed)),
            std::string::npos);
  expect_well_formed(s, dir_);
}

TEST_F(OfflineRun, FromTheRecordingAloneTheSameFigures) {
  const fs::path d = fresh_dir("mcap");
  fs::copy_file(dir_ / "recording.mcap", d / "recording.mcap");
  const Summary a = build_summary(opts(dir_));
  const Summary b = build_summary(opts(d));
  EXPECT_EQ(b.telemetry_source, (d / "recording.mcap").string());
  EXPECT_EQ(b.rows, a.rows);
  for (const char* k : {"duration_s", "max_speed_mps", "max_abs_ay_head_mps2",
                        "strut_tracking_rms_m", "cueing_rmse_y_mps2", "cueing_corr_x"})
    EXPECT_DOUBLE_EQ(b.figures.at(k), a.figures.at(k)) << k;
  // What ran comes from the recording's metadata (its scenario file is recorded in it).
  EXPECT_NE(b.html.find("ISO 3888-1 double lane change"), std::string::npos);
  EXPECT_NE(b.html.find("road edges"), std::string::npos);
  EXPECT_NE(b.html.find("recording completed"), std::string::npos);
  expect_well_formed(b, d);
  // No temporary export left behind in the folder.
  EXPECT_EQ(std::distance(fs::directory_iterator(d), fs::directory_iterator()), 1);
  // A recording cut in half (a crash) still summarises up to the damage, and says so.
  const auto size = fs::file_size(d / "recording.mcap");
  fs::resize_file(d / "recording.mcap", size / 2);
  const Summary h = build_summary(opts(d));
  std::cout << "[ figure ] half a recording: " << h.rows << " of " << a.rows << " ticks\n";
  EXPECT_GT(h.rows, 0u);
  EXPECT_LT(h.rows, a.rows);
  EXPECT_TRUE(h.html.find("damaged after") != std::string::npos ||
              h.html.find("not closed properly") != std::string::npos);
  fs::remove_all(d);
}

TEST_F(OfflineRun, CommandLineWritesThePage) {
  const fs::path out = dir_ / "custom.html";
  std::string msg;
  ASSERT_EQ(run((kBin / "nonrt_report_summary_cli").string() + " summary " + dir_.string() +
                    " --out " + out.string() + " --title 'Seed check <1>' --participant P07 " +
                    "--notes 'first drive'",
                &msg),
            0)
      << msg;
  EXPECT_NE(msg.find("sections: figures path"), std::string::npos) << msg;
  std::ifstream in(out);
  const std::string html((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(html.find("<h1>Seed check &lt;1&gt;</h1>"), std::string::npos);
  EXPECT_NE(html.find("P07"), std::string::npos);
  EXPECT_NE(html.find("first drive"), std::string::npos);
  fs::remove(out);
}

// ---- synthetic folders --------------------------------------------------------------------------

const unsigned char kPng1x1[] = {
    0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a, 0x00, 0x00, 0x00, 0x0d, 0x49, 0x48,
    0x44, 0x52, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x01, 0x08, 0x06, 0x00, 0x00,
    0x00, 0x1f, 0x15, 0xc4, 0x89, 0x00, 0x00, 0x00, 0x0d, 0x49, 0x44, 0x41, 0x54, 0x78,
    0xda, 0x63, 0x64, 0x60, 0xf8, 0x5f, 0x0f, 0x00, 0x02, 0x87, 0x01, 0x80, 0xeb, 0x47,
    0xba, 0x92, 0x00, 0x00, 0x00, 0x00, 0x49, 0x45, 0x4e, 0x44, 0xae, 0x42, 0x60, 0x82};

// A live-style run of 5 s at 1 kHz whose core stalls at 2.0 s: the DAQ takes over at 2.0105 s,
// the supervisor latches "feedback lost" (cause 2) at 2.5 s; no platform pose/force columns.
void write_takeover_run(const fs::path& d) {
  std::ofstream t(d / "telemetry.csv");
  t << "t_s,x_m,y_m,speed_mps,steer_wheel_rad,throttle,brake,ax_mps2,ay_mps2,fault,motion_state,"
       "daq_engaged,gap_before,wake_latency_us,overruns";
  for (int i = 1; i <= 6; ++i) t << ",len_cmd_" << i << "_m";
  for (int i = 1; i <= 6; ++i) t << ",len_meas_" << i << "_m";
  t << "\n";
  for (int k = 1; k <= 5000; ++k) {
    const double ts = k * 1e-3;
    const bool daq = ts >= 2.0105;
    const int fault = ts >= 2.5 ? 0x200 : 0;
    const int state = ts < 0.5 ? 1 : ts < 2.5 ? 4 : 5;
    const std::uint64_t gap = k == 1200 ? 7 : 0;
    t << ts << "," << 10 * ts << "," << 0.1 * ts * ts << "," << 10 + std::sin(ts) << ","
      << 0.2 * std::sin(3 * ts) << ",0.3,0," << 0.5 * std::cos(ts) << "," << std::sin(2 * ts) << ","
      << fault << "," << state << "," << (daq ? 1 : 0) << "," << gap << "," << (30 + k % 17)
      << ",0";
    for (int i = 1; i <= 6; ++i) t << "," << 1.78 + 0.01 * std::sin(ts + i);
    for (int i = 1; i <= 6; ++i) t << "," << 1.78 + 0.01 * std::sin(ts + i) + 0.0005 * (k % 3 - 1);
    t << "\n";
  }
  std::ofstream h(d / "homing_trace.csv");
  h << "t_s,state";
  for (int i = 1; i <= 6; ++i) h << ",len_" << i << "_m";
  for (int i = 1; i <= 6; ++i) h << ",valve_" << i;
  h << ",sent\n";
  for (int k = 1000; k <= 4000; ++k) {
    const double ts = k * 1e-3 + 0.0005;
    const int state = ts < 2.0105 ? 1 : ts < 3.2005 ? 2 : 3;
    h << ts << "," << state;
    for (int i = 1; i <= 6; ++i) h << "," << 1.78 + 0.05 * std::exp(-(std::max(ts, 2.0) - 2.0));
    for (int i = 1; i <= 6; ++i) {
      if (k % 500 == 0)
        h << ",nan";  // a cycle that sent nothing
      else
        h << "," << (state == 2 ? -0.05 * std::exp(-(ts - 2.0105)) : 0.001 * i);
    }
    h << "," << (k % 500 == 0 ? 0 : 1) << "\n";
  }
  // The core's latency histogram: wake-up latency 20..59 µs, compute time 100..119 µs.
  drivesim::latency::LatencySnapshot snap;
  snap.source = "test";
  snap.ticks = 5000;
  snap.period_ns = 1000000;
  snap.has_overruns = true;
  snap.overruns = 3;
  drivesim::latency::HistogramSeries w{
      "wake-up latency", std::vector<std::uint64_t>(200), 0, 0, 0, 0, 0};
  drivesim::latency::HistogramSeries c{
      "compute time", std::vector<std::uint64_t>(200), 0, 0, 0, 0, 0};
  for (int k = 0; k < 5000; ++k) {
    ++w.bins[static_cast<std::size_t>(20 + k % 40)];
    ++c.bins[static_cast<std::size_t>(100 + k % 20)];
  }
  w.count = c.count = 5000;
  w.min_ns = 20000, w.max_ns = 59400, w.avg_ns = 39500;
  c.min_ns = 100000, c.max_ns = 119800, c.avg_ns = 109500;
  snap.series = {w, c};
  std::ofstream(d / "latency.hist") << drivesim::latency::format_cyclictest(snap);
  fs::create_directories(d / "visual");
  for (int k = 0; k < 20; ++k) {
    char n[32];
    std::snprintf(n, sizeof n, "frame_%05d.png", k);
    std::ofstream(d / "visual" / n, std::ios::binary)
        .write(reinterpret_cast<const char*>(kPng1x1), sizeof kPng1x1);
  }
  std::ofstream(d / "visual" / "run.mp4") << "not really a video";
  std::ofstream(d / "audio.wav") << "RIFF";
}

TEST(SyntheticRun, TakeoverHomingTraceLatencyFramesAndSound) {
  const fs::path d = fresh_dir("takeover");
  write_takeover_run(d);
  const Summary s = build_summary(opts(d));
  const auto& F = s.figures;
  // The result line says both what the DAQ did and the latched fault.
  EXPECT_NE(s.html.find("class=\"result bad\""), std::string::npos);
  EXPECT_NE(s.html.find("Parked by the DAQ: its watchdog took over at t = 2.011 s"),
            std::string::npos);
  EXPECT_NE(s.html.find("motion supervisor: feedback lost (first at t = 2.500 s)"),
            std::string::npos);
  EXPECT_NE(s.html.find("final supervisor state FAULT"), std::string::npos);
  // The homing trace: the take-over instant (first cycle in homing), the time to park.
  ASSERT_TRUE(has_section(s, "homing"));
  EXPECT_NEAR(F.at("homing_takeover_t_s"), 2.0105, 1e-9);
  EXPECT_NEAR(F.at("homing_time_to_park_s"), 3.2005 - 2.0105, 1e-9);
  EXPECT_NE(s.html.find(">take-over</text>"), std::string::npos) << "the instant is marked";
  // Valve steps: at the take-over 0.001·6 → −0.05 (the largest), the NaN cycles skipped.
  EXPECT_NEAR(F.at("homing_max_valve_step"), 0.05 * std::exp(-0.0) + 0.006, 1e-4);
  // Latency from the histogram: p50 is the upper edge of the bin holding the 2500th sample.
  ASSERT_TRUE(has_section(s, "latency"));
  EXPECT_DOUBLE_EQ(F.at("latency_p50_us"), 40);
  EXPECT_DOUBLE_EQ(F.at("latency_max_us"), 59.4);
  EXPECT_DOUBLE_EQ(F.at("overruns"), 3);
  // Gaps from gap_before.
  EXPECT_DOUBLE_EQ(F.at("gaps"), 1);
  EXPECT_DOUBLE_EQ(F.at("ticks_lost"), 7);
  // Frames: six thumbnails spread over the run, relative links; the video and the sound linked.
  ASSERT_TRUE(has_section(s, "frames"));
  EXPECT_NE(s.html.find("src=\"visual/frame_00000.png\""), std::string::npos);
  EXPECT_NE(s.html.find("src=\"visual/frame_00019.png\""), std::string::npos);
  std::size_t thumbs = 0;
  for (std::size_t i = 0; (i = s.html.find("<img ", i)) != std::string::npos; ++i) ++thumbs;
  EXPECT_EQ(thumbs, 6u);
  EXPECT_NE(s.html.find("href=\"visual/run.mp4\""), std::string::npos);
  ASSERT_TRUE(has_section(s, "audio"));
  EXPECT_NE(s.html.find("src=\"audio.wav\""), std::string::npos);
  // What the telemetry lacks is said, by column.
  EXPECT_FALSE(has_section(s, "cueing"));
  EXPECT_NE(s.omitted.at("cueing").find("plat_fx_mps2"), std::string::npos);
  EXPECT_NE(s.omitted.at("pose").find("plat_x_m"), std::string::npos);
  EXPECT_TRUE(has_section(s, "struts"));
  EXPECT_NE(s.html.find("steering_torque_nm"), std::string::npos) << "noted in the vehicle section";
  EXPECT_EQ(F.count("cueing_rmse_y_mps2"), 0u) << "no cueing figure invented";
  expect_well_formed(s, d);
  // Without the histogram the latency comes from the telemetry's wake_latency_us (order
  // statistics: the value of rank ⌈q·N⌉), re-plotted over time.
  {
    const fs::path hist = d / "latency.hist";
    fs::rename(hist, d / "latency.hist.away");
    std::vector<double> w;
    for (int k = 1; k <= 5000; ++k) w.push_back(30 + k % 17);
    std::sort(w.begin(), w.end());
    const Summary nh = build_summary(opts(d));
    EXPECT_DOUBLE_EQ(nh.figures.at("latency_p50_us"), w[2500 - 1]);
    EXPECT_DOUBLE_EQ(nh.figures.at("latency_p99_us"), w[4950 - 1]);
    EXPECT_DOUBLE_EQ(nh.figures.at("latency_max_us"), w.back());
    EXPECT_TRUE(has_section(nh, "latency"));
    EXPECT_NE(nh.html.find("from the telemetry's wake_latency_us"), std::string::npos);
    fs::rename(d / "latency.hist.away", hist);
  }
  // A page written elsewhere links back into the folder.
  SummaryOptions o = opts(d);
  o.out = d.parent_path() / ("elsewhere-" + std::to_string(getpid()) + ".html");
  const Summary e = build_summary(o);
  EXPECT_NE(e.html.find("src=\"" + d.filename().string() + "/visual/frame_00000.png\""),
            std::string::npos);
  if (const char* keep = std::getenv("DRIVESIM_REPORT_KEEP")) {
    std::ofstream(fs::path(keep) / "takeover-summary.html") << s.html;
    fs::copy(d, fs::path(keep) / "takeover",
             fs::copy_options::recursive | fs::copy_options::overwrite_existing);
  }
  fs::remove_all(d);
}

// 10 minutes at 1 kHz: the page stays small and fast, and a one-tick spike is still the peak.
TEST(SyntheticRun, TenMinutesAtOneKilohertzStaysSmall) {
  const fs::path d = fresh_dir("long");
  {
    std::ofstream t(d / "telemetry.csv");
    t << "t_s,x_m,y_m,speed_mps,ay_mps2,motion_state,gap_before\n";
    char line[160];
    for (int k = 1; k <= 600000; ++k) {
      const double ts = k * 1e-3;
      const double ay = k == 345678 ? 12.5 : std::sin(ts);
      const int n = std::snprintf(line, sizeof line, "%.3f,%.4f,%.4f,%.5f,%.6f,4,0\n", ts,
                                  100 * std::cos(ts / 60), 100 * std::sin(ts / 60),
                                  20 + std::sin(ts / 7), ay);
      t.write(line, n);
    }
  }
  const auto t0 = std::chrono::steady_clock::now();
  const Summary s = build_summary(opts(d));
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::cout << "[ figure ] 600000 rows (" << fs::file_size(d / "telemetry.csv") / (1 << 20)
            << " MB of CSV) summarised in " << wall << " s; page " << s.html.size() / 1024
            << " kB\n";
  EXPECT_EQ(s.rows, 600000u);
  EXPECT_LT(s.html.size(), 2u << 20);
  EXPECT_DOUBLE_EQ(s.figures.at("max_abs_ay_head_mps2"), 12.5);
  EXPECT_DOUBLE_EQ(s.figures.at("duration_s"), 599.999);
  expect_well_formed(s, d);
  fs::remove_all(d);
}

TEST(Envelope, KeepsEveryPeakInBoundedPoints) {
  drivesim::report::Envelope e(300);
  for (int k = 0; k < 600000; ++k) {
    const double v = k == 123457 ? 9.0 : k == 400001 ? -7.0 : std::sin(k * 1e-3);
    e.add(k * 1e-3, v);
  }
  std::vector<double> x, y;
  e.points(x, y);
  EXPECT_LE(x.size(), 4u * 300u);
  EXPECT_GE(x.size(), 2u * 300u);
  EXPECT_DOUBLE_EQ(*std::max_element(y.begin(), y.end()), 9.0);
  EXPECT_DOUBLE_EQ(*std::min_element(y.begin(), y.end()), -7.0);
  // The spike keeps its time, and the points stay in time order.
  EXPECT_DOUBLE_EQ(x[static_cast<std::size_t>(std::max_element(y.begin(), y.end()) - y.begin())],
                   123.457);
  EXPECT_TRUE(std::is_sorted(x.begin(), x.end()));
  // A short signal is drawn sample by sample.
  drivesim::report::Envelope s(300);
  for (int k = 0; k < 100; ++k) s.add(k, k * k);
  s.points(x, y);
  EXPECT_EQ(x.size(), 100u);
}

// ---- a look at the pages

// The offline run's page and the take-over page rendered by Debian's Chromium into
// BUILD/test-output/report/ (HTML and PNG, printed) for a person to look at; checked here only in
// that the browser renders them at the asked size.
TEST_F(OfflineRun, RenderedByChromiumForALook) {
  if (run("command -v chromium >/dev/null") != 0) {
    std::cout << "chromium is not installed (apt-get install chromium): nothing rendered\n";
    std::exit(77);
  }
  const fs::path out = DRIVESIM_TEST_OUTPUT_DIR;
  fs::create_directories(out);
  const fs::path synth = out / "takeover";
  fs::remove_all(synth);
  fs::create_directories(synth);
  write_takeover_run(synth);
  SummaryOptions o = opts(dir_);
  o.out = out / "offline-summary.html";  // links into the run folder from there
  std::ofstream(*o.out) << build_summary(o).html;
  std::ofstream(synth / "summary.html") << build_summary(opts(synth)).html;
  const std::pair<fs::path, fs::path> pages[] = {
      {out / "offline-summary.html", out / "offline-summary.png"},
      {synth / "summary.html", out / "takeover-summary.png"}};
  for (const auto& [page, png] : pages) {
    const fs::path profile = fresh_dir("chromium-profile");
    std::string log;
    const int st =
        run("timeout 120 chromium --headless --no-sandbox --disable-gpu "
            "--disable-background-networking --no-first-run --hide-scrollbars "
            "--user-data-dir=" +
                profile.string() + " --window-size=1200,3000 " + "--screenshot=" + png.string() +
                " file://" + page.string(),
            &log);
    fs::remove_all(profile);
    ASSERT_EQ(st, 0) << log;
    std::ifstream in(png, std::ios::binary);
    unsigned char h[24] = {};
    in.read(reinterpret_cast<char*>(h), sizeof h);
    ASSERT_EQ(std::string(reinterpret_cast<char*>(h) + 1, 3), "PNG");
    const unsigned width = (unsigned{h[16]} << 24) | (unsigned{h[17]} << 16) |
                           (unsigned{h[18]} << 8) | unsigned{h[19]};
    EXPECT_EQ(width, 1200u);
    std::cout << "[ look ] " << page.string() << " -> " << png.string() << "\n";
  }
}

// ---- bad input
// ------------------------------------------------------------------------------------

std::string error_of(const SummaryOptions& o) {
  try {
    build_summary(o);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(BadInput, ErrorsNameTheFileLineAndColumn) {
  const fs::path d = fresh_dir("bad");
  EXPECT_NE(error_of(opts(d / "nothere")).find("not a directory"), std::string::npos);
  EXPECT_NE(error_of(opts(d)).find("no telemetry.csv and no recording.mcap"), std::string::npos);

  std::ofstream(d / "telemetry.csv") << "t_s,speed_mps\n0.001,1\n0.002,x1\n";
  std::string e = error_of(opts(d));
  EXPECT_NE(
      e.find((d / "telemetry.csv").string() + ":3:7: column 'speed_mps': 'x1' is not a number"),
      std::string::npos)
      << e;
  std::ofstream(d / "telemetry.csv") << "t_s,speed_mps\n0.001,1\n0.002\n";
  e = error_of(opts(d));
  EXPECT_NE(e.find("telemetry.csv:3: 1 cells, the header has 2"), std::string::npos) << e;
  std::ofstream(d / "telemetry.csv") << "speed_mps\n1\n";
  EXPECT_NE(error_of(opts(d)).find("no 't_s' (or 'sim_time_s') column"), std::string::npos);
  std::ofstream(d / "telemetry.csv") << "t_s,speed_mps\n";
  EXPECT_NE(error_of(opts(d)).find("no data rows"), std::string::npos);

  std::ofstream(d / "telemetry.csv") << "t_s,speed_mps\n0.001,1\n";
  std::ofstream(d / "run.json") << "{\"scenario\": 3}";
  EXPECT_NE(error_of(opts(d)).find("run.json: 'scenario' is not a string"), std::string::npos);
  std::ofstream(d / "run.json") << "{\"scenario\": ";
  EXPECT_NE(error_of(opts(d)).find("run.json: not valid JSON"), std::string::npos);
  fs::remove(d / "run.json");

  std::ofstream(d / "homing_trace.csv") << "t_s,state,len_1_m\n0,1,1.7\n";
  EXPECT_NE(error_of(opts(d)).find("homing_trace.csv: no 'len_2_m' column"), std::string::npos);
  fs::remove(d / "homing_trace.csv");

  std::ofstream(d / "latency.hist") << "000000 12\n# Total: 000000012\nbogus\n";
  e = error_of(opts(d));
  EXPECT_NE(e.find("latency.hist"), std::string::npos) << e;
  fs::remove(d / "latency.hist");

  SummaryOptions o = opts(d);
  o.scenario = d / "missing.toml";
  EXPECT_NE(error_of(o).find("--scenario"), std::string::npos);

  fs::remove_all(d);
}

TEST(BadInput, CommandLineExitCodes) {
  const std::string cli = (kBin / "nonrt_report_summary_cli").string();
  std::string out;
  EXPECT_EQ(run(cli + " summary", &out), 2);
  EXPECT_NE(out.find("expected exactly one run folder"), std::string::npos) << out;
  EXPECT_EQ(run(cli + " summary --bogus x", &out), 2);
  EXPECT_EQ(run(cli + " summary --help", &out), 0);
  EXPECT_NE(out.find("usage: drivesim summary DIR"), std::string::npos);
  const fs::path d = fresh_dir("cli");
  std::ofstream(d / "telemetry.csv") << "t_s,speed_mps\n0.001,1\n0.002,nope\n";
  EXPECT_EQ(run(cli + " summary " + d.string(), &out), 1);
  EXPECT_NE(out.find("drivesim summary: " + (d / "telemetry.csv").string() + ":3:"),
            std::string::npos)
      << out;
  EXPECT_FALSE(fs::exists(d / "summary.html"));
  fs::remove_all(d);
}

}  // namespace
