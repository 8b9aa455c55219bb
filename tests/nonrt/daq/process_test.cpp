// drivesim-daq and drivesim-rig-sim as processes on the simulated CAN bus, with drivesim-core
// (live, rig = "daq"), drivesim-driver and drivesim record: the platform homes from its end
// stops through the link, parks, resumes and follows the washout; the rig-sim killed → the
// core's supervisor holds with "feedback lost"; the core killed or stopped (SIGSTOP) →
// drivesim-daq takes over, homes and parks the platform at neutral and holds it until told;
// drivesim-daq killed → the rig-sim's watchdog closes the valves and holds. Phases are found in
// the recording, the traces and the logs; the only time bounds are generous ones against hangs.

#include "process.hpp"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "drivesim/nonrt/svg_plot.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kBin = DRIVESIM_BIN_DIR;
const std::string kSrc = DRIVESIM_SOURCE_DIR;
const std::string kDemo = kSrc + "/config/scenarios/demo.toml";

using drivesim::test::Result;
using drivesim::test::slurp;

// The whole command line in one `sh -c` (its pipelines and `&` then live under one timeout).
Result sh(const std::string& cmd) { return drivesim::test::sh("sh -c '" + cmd + "'"); }

struct Rec {
  std::vector<std::string> names;
  std::vector<std::vector<double>> rows;
  std::size_t col(const std::string& n) const {
    for (std::size_t i = 0; i < names.size(); ++i)
      if (names[i] == n) return i;
    ADD_FAILURE() << "no column " << n;
    return 0;
  }
};

Rec read_csv(const fs::path& p) {
  Rec r;
  std::ifstream in(p);
  std::string line;
  std::getline(in, line);
  std::stringstream hs(line);
  for (std::string c; std::getline(hs, c, ',');) r.names.push_back(c);
  while (std::getline(in, line)) {
    std::vector<double> v;
    std::stringstream ls(line);
    for (std::string c; std::getline(ls, c, ',');) v.push_back(std::strtod(c.c_str(), nullptr));
    if (v.size() == r.names.size()) r.rows.push_back(std::move(v));
  }
  return r;
}

class DaqProcess : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/drivesim-daq-XXXXXX";
    dir_ = mkdtemp(tmpl);
    instance_ = "dq" + std::to_string(::getpid());
    // The shipped rig file with absolute paths and the actuators behind the DAQ link.
    std::string rig = slurp(kSrc + "/config/rig.toml");
    rig = std::regex_replace(rig, std::regex(R"(= "([A-Za-z0-9_/.-]+\.toml)\")"),
                             "= \"" + kSrc + "/config/$1\"");
    rig = std::regex_replace(rig, std::regex(R"(rig = "simulated")"), "rig = \"daq\"");
    rig = std::regex_replace(rig, std::regex(R"(instance = "default")"),
                             "instance = \"" + instance_ + "\"");
    // The shipped 5 ms feedback timeout is shorter than this shared VM's worst scheduling stalls
    // (the core's own wake-up latency reaches 5 … 9 ms under load, and a stall of the whole VM
    // makes every sample look late): spurious "feedback lost" faults would keep the platform
    // from ever reaching RUN (and each makes drivesim-daq take over). 40 ms keeps the tests
    // about the link, not about the VM (20 ms still gave one in a SIGSTOP drill).
    rig = std::regex_replace(rig, std::regex(R"(feedback_timeout_ms = 5\b)"),
                             "feedback_timeout_ms = 40");
    std::ofstream(dir_ / "rig.toml") << rig;
    const std::string platform = kSrc + "/config/platform/seed_6dof.toml";
    const std::string host_sock = (dir_ / "daq.can").string(),
                      dev_sock = (dir_ / "rig.can").string();
    write_daq("");
    std::ofstream(dir_ / "rig_sim.toml") << "[rig_sim]\nplatform = \"" << platform
                                         << "\"\nstart = \"end_stops\"\n[bus]\nbackend = \"sim\"\n"
                                            "socket = \""
                                         << dev_sock << "\"\npeer = \"" << host_sock << "\"\n";
  }
  void TearDown() override {
    // Kept on failure, or when DRIVESIM_KEEP_TEST_DIR is set (to look at the traces).
    if (!HasFailure() && !std::getenv("DRIVESIM_KEEP_TEST_DIR")) fs::remove_all(dir_);
    fs::remove("/dev/shm/drivesim." + instance_ + ".core");
    fs::remove("/dev/shm/drivesim." + instance_ + ".daq");  // a killed bridge leaves it
  }
  // The DAQ file, with `extra` lines in [daq].
  // The heartbeat timeout is 25 ms instead of the shipped 10 ms for the same reason as the
  // core's feedback timeout above: the core's own stalls on this shared VM reach 10 … 20 ms, and
  // each would be a (correct, but here spurious) take-over that parks the platform for the rest
  // of the test.
  void write_daq(const std::string& extra) const {
    const std::string platform = kSrc + "/config/platform/seed_6dof.toml";
    std::ofstream(dir_ / "daq.toml")
        << "[daq]\nplatform = \"" << platform << "\"\nheartbeat_timeout_ms = 25\n"
        << extra << "[bus]\nbackend = \"sim\"\nsocket = \"" << (dir_ / "daq.can").string()
        << "\"\npeer = \"" << (dir_ / "rig.can").string() << "\"\n";
  }
  std::string daq_cli(const std::string& what) const {
    return kBin + "/drivesim-daq " + what + " --instance " + instance_;
  }
  std::string p(const char* name) const { return (dir_ / name).string(); }
  // The shell lines starting each process in the background ($RS, $CORE, $DAQ hold their pids),
  // the core running for core_s, the rig-sim for rig_sim_s.
  std::string start_all(double core_s, double rig_sim_s, bool trace = false) const {
    const std::string daq_trace = trace ? " --trace " + p("daq_trace.csv") : std::string();
    const std::string wait_seg = "w=0; while [ ! -e /dev/shm/drivesim." + instance_ +
                                 ".core ] && [ $w -lt 200 ]; do sleep 0.05; w=$((w+1)); done; ";
    return kBin + "/drivesim-rig-sim -q -c " + p("rig_sim.toml") + " -d " +
           std::to_string(rig_sim_s) + (trace ? " --trace " + p("trace.csv") : std::string()) +
           " --rt-priority 70 > " + p("rig_sim.log") + " 2>&1 & RS=$!; " + kBin +
           "/drivesim-core --config " + p("rig.toml") + " --instance " + instance_ +
           " --duration " + std::to_string(core_s) + " > " + p("core.log") + " 2>&1 & CORE=$!; " +
           wait_seg + kBin + "/drivesim-daq -c " + p("daq.toml") + " --instance " + instance_ +
           daq_trace + " --rt-priority 75 > " + p("daq.log") + " 2>&1 & DAQ=$!; " + kBin +
           "/drivesim-driver -q --instance " + instance_ + " " + kDemo + " > " + p("driver.log") +
           " 2>&1 & " + kBin + "/drivesim record -q --instance " + instance_ + " --csv " +
           p("rec.csv") + " > " + p("record.log") + " 2>&1 & ";
  }
  std::string logs() const {
    return "\n--- core\n" + slurp(dir_ / "core.log") + "--- daq\n" + slurp(dir_ / "daq.log") +
           "--- rig-sim\n" + slurp(dir_ / "rig_sim.log") + "--- driver\n" +
           slurp(dir_ / "driver.log") + "--- record\n" + slurp(dir_ / "record.log");
  }
  fs::path dir_;
  std::string instance_;
};

// The platform's states in the recording, in order (runs of one state collapsed).
std::vector<int> states(const Rec& r) {
  std::vector<int> s;
  const std::size_t c = r.col("motion_state");
  for (const auto& row : r.rows)
    if (s.empty() || s.back() != static_cast<int>(row[c])) s.push_back(static_cast<int>(row[c]));
  return s;
}
bool contains_in_order(const std::vector<int>& s, std::initializer_list<int> want) {
  auto it = s.begin();
  for (int w : want) {
    it = std::find(it, s.end(), w);
    if (it == s.end()) return false;
    ++it;
  }
  return true;
}
std::string str(const std::vector<int>& s) {
  std::string o;
  for (int x : s) o += std::to_string(x) + " ";
  return o;
}

TEST_F(DaqProcess, HomesFromTheEndStopsParksResumesAndFollowsThroughTheCanLink) {
  const Result r = sh(start_all(12, 14) + "wait");
  ASSERT_EQ(r.status, 0) << r.out << logs();
  const Rec rec = read_csv(p("rec.csv"));
  ASSERT_GT(rec.rows.size(), 5000u) << logs();
  // At power-up the struts rest on their lower end stops (1.40 m for the seed platform).
  const std::size_t meas1 = rec.col("len_meas_1_m"), state = rec.col("motion_state");
  double lowest = 10;
  for (const auto& row : rec.rows)
    if (row[meas1] > 0) lowest = std::min(lowest, row[meas1]);
  EXPECT_LT(lowest, 1.405) << logs();
  const std::vector<int> s = states(rec);
  // HOLD → HOMING → PARKED → RESUMING → RUN.
  EXPECT_TRUE(contains_in_order(s, {0, 1, 2, 3, 4})) << str(s) << logs();
  // Once running, the measured lengths follow the setpoints (a few mm).
  double worst = 0, stroke = 0, sum2 = 0, t_worst = 0;
  std::size_t running = 0;
  for (const auto& row : rec.rows) {
    if (static_cast<int>(row[state]) != 4) continue;
    ++running;
    for (int i = 1; i <= 6; ++i) {
      const double cmd = row[rec.col("len_cmd_" + std::to_string(i) + "_m")];
      const double meas = row[rec.col("len_meas_" + std::to_string(i) + "_m")];
      if (std::abs(cmd - meas) > worst) t_worst = row[rec.col("t_s")];
      worst = std::max(worst, std::abs(cmd - meas));
      sum2 += (cmd - meas) * (cmd - meas);
      stroke = std::max(stroke, std::abs(cmd - 1.78122));
    }
  }
  EXPECT_GT(running, 100u) << logs();
  // "A few mm": 0.2 mm typically here; a scheduling stall of the shared VM can leave one tick's
  // feedback late and add a millimetre or two.
  EXPECT_LT(worst, 0.005) << logs();
  std::printf(
      "[ figures ] running %zu ticks, |len_cmd - len_meas| RMS %.3f mm, largest %.3f mm "
      "(at %.3f s), largest excursion from neutral %.1f mm\n",
      running, 1e3 * std::sqrt(sum2 / (6.0 * static_cast<double>(running))), worst * 1e3, t_worst,
      stroke * 1e3);
  // Both programs ran to their ends and counted what they refused.
  const std::string daq = slurp(dir_ / "daq.log"), rs = slurp(dir_ / "rig_sim.log");
  EXPECT_NE(daq.find("stopped (the core stopped)"), std::string::npos) << logs();
  EXPECT_NE(daq.find("refused: 0 stale, 0 invalid, 0 unknown id"), std::string::npos) << logs();
  EXPECT_NE(rs.find("refused: 0 stale, 0 invalid, 0 unknown id"), std::string::npos) << logs();
  EXPECT_NE(rs.find("starting resting on the lower end stops"), std::string::npos) << logs();
}

TEST_F(DaqProcess, RigSimKilledTheCoreHoldsWithFeedbackLost) {
  // Malformed traffic at the bridge first (counted, never published), then the rig-sim killed.
  const Result r =
      sh(start_all(12, 30) + "sleep 5; " + kBin + "/nonrt_daq_inject " + p("daq.can") + " " +
         p("inject.can") + " > " + p("inject.log") + " 2>&1; sleep 4; kill $RS; wait");
  ASSERT_EQ(r.status, 0) << r.out << logs();
  const Rec rec = read_csv(p("rec.csv"));
  ASSERT_GT(rec.rows.size(), 5000u) << logs();
  const std::vector<int> s = states(rec);
  EXPECT_TRUE(contains_in_order(s, {1, 2})) << str(s) << logs();  // it homed through the link
  const auto& last = rec.rows.back();
  EXPECT_EQ(static_cast<int>(last[rec.col("motion_state")]), 0) << str(s) << logs();  // HOLD
  const auto fault = static_cast<std::uint32_t>(last[rec.col("fault")]);
  EXPECT_EQ((fault >> 8) & 0xFF, 2u) << logs();  // latched: feedback lost
  EXPECT_NE(slurp(dir_ / "core.log").find("fault feedback lost"), std::string::npos) << logs();
  const std::string daq = slurp(dir_ / "daq.log");
  EXPECT_NE(daq.find("DAQ feedback lost"), std::string::npos) << logs();
  // The core's latched fault made the bridge take over, which without feedback can only keep
  // the valves closed.
  EXPECT_NE(daq.find("took over (core fault"), std::string::npos) << logs();
  std::smatch nf;
  ASSERT_TRUE(std::regex_search(daq, nf,
                                std::regex(R"(([0-9]+) cycles without feedback while taken over)")))
      << logs();
  EXPECT_GT(std::stoull(nf[1]), 100u) << logs();
  // The injected traffic: 3 datagrams that are not frames (the bus refuses them), 3 frames the
  // protocol refuses (wrong DLC, undeclared state, actuator out of range).
  EXPECT_NE(slurp(dir_ / "inject.log").find("3 garbage datagrams, 3 refusable frames"),
            std::string::npos)
      << slurp(dir_ / "inject.log");
  EXPECT_NE(daq.find("0 stale, 3 invalid, 0 unknown id"), std::string::npos) << logs();
  EXPECT_NE(daq.find("rx invalid 3,"), std::string::npos) << logs();
}

TEST_F(DaqProcess, CoreKilledTheBridgeParksAtNeutralThenLeavesTheRigToItsWatchdog) {
  const Result r = sh(start_all(60, 18) + "sleep 9; kill -KILL $CORE; wait");
  ASSERT_EQ(r.status, 0) << r.out << logs();
  const std::string rs = slurp(dir_ / "rig_sim.log"), daq = slurp(dir_ / "daq.log");
  // Its heartbeat stalled (10 ms) or its process gone (checked every 100 ms), whichever first.
  EXPECT_TRUE(daq.find("took over (core heartbeat stalled") != std::string::npos ||
              daq.find("took over (core stopped") != std::string::npos)
      << logs();
  EXPECT_NE(daq.find("stopped (the core stopped)"), std::string::npos) << logs();
  std::smatch m;
  ASSERT_TRUE(std::regex_search(
      daq, m, std::regex(R"(parked ([0-9.]+) s after the take-over, ([0-9.]+) mm from neutral)")))
      << logs();
  EXPECT_LT(std::stod(m[2]), 1.0) << logs();
  // The bridge gone, the DAQ's own watchdog closes the valves: the platform holds and settles.
  EXPECT_NE(rs.find("watchdog: commands stopped, valves closed, holding"), std::string::npos)
      << logs();
  EXPECT_NE(rs.find("watchdog hold for"), std::string::npos) << logs();
  std::printf("[ figures ] core killed: parked %s s after the take-over, %s mm from neutral\n",
              m[1].str().c_str(), m[2].str().c_str());
}

// The bridge's trace (--trace): rows of t_s, state, len_1..6_m, valve_1..6, sent.
struct DrillFigures {
  std::size_t k_last_relay = 0, k_takeover = 0, k_park = 0;
  double takeover_delay_s = 0, park_s = 0, final_error_m = 0, peak_speed_mps = 0;
  double takeover_step = 0, max_valve_change = 0, lmin = 10, lmax = 0;
  bool ok = false;
};

DrillFigures drill_figures(const Rec& tr, double t_until) {
  DrillFigures f;
  const std::size_t st = tr.col("state"), sent = tr.col("sent"), t = tr.col("t_s");
  std::size_t k = 0;
  while (k < tr.rows.size() && tr.rows[k][st] != 2) {
    if (tr.rows[k][st] == 1 && tr.rows[k][sent] == 1) f.k_last_relay = k;
    ++k;
  }
  if (k == tr.rows.size() || f.k_last_relay == 0) return f;
  f.k_takeover = k;
  while (k < tr.rows.size() && tr.rows[k][st] != 3) ++k;
  if (k == tr.rows.size()) return f;
  f.k_park = k;
  f.takeover_delay_s = tr.rows[f.k_takeover][t] - tr.rows[f.k_last_relay][t];
  f.park_s = tr.rows[f.k_park][t] - tr.rows[f.k_takeover][t];
  const auto len = [&](std::size_t row, int i) {
    return tr.rows[row][tr.col("len_" + std::to_string(i) + "_m")];
  };
  const auto valve = [&](std::size_t row, int i) {
    return tr.rows[row][tr.col("valve_" + std::to_string(i))];
  };
  for (int i = 1; i <= 6; ++i)
    f.takeover_step =
        std::max(f.takeover_step, std::abs(valve(f.k_takeover, i) - valve(f.k_last_relay, i)));
  // Strut speeds from the lengths (quantised to 20 µm) over 50 ms windows.
  std::size_t k_end = f.k_park;
  while (k_end + 1 < tr.rows.size() && tr.rows[k_end + 1][t] < t_until &&
         tr.rows[k_end + 1][st] >= 2)
    ++k_end;
  // A cycle with the valves closed (feedback lost: every strut's command exactly 0, the enable
  // flag off) is the deliberate closure DaqTakeover's tests assert, not a step of the homing
  // loop; the change per cycle is taken between driven cycles.
  const auto closed = [&](std::size_t row) {
    for (int i = 1; i <= 6; ++i)
      if (valve(row, i) != 0.0) return false;
    return true;
  };
  for (std::size_t j = f.k_takeover; j <= k_end; ++j) {
    for (int i = 1; i <= 6; ++i) {
      f.lmin = std::min(f.lmin, len(j, i));
      f.lmax = std::max(f.lmax, len(j, i));
      if (j > f.k_takeover && j <= f.k_park && tr.rows[j][sent] == 1 && tr.rows[j - 1][sent] == 1 &&
          !closed(j) && !closed(j - 1))
        f.max_valve_change = std::max(f.max_valve_change, std::abs(valve(j, i) - valve(j - 1, i)));
      // Over 50 ms of the bridge's clock: a stalled cycle's catch-up (several cycles at once,
      // the feedback behind) does not look like speed.
      std::size_t j0 = j;
      while (j0 > f.k_takeover && tr.rows[j][t] - tr.rows[j0][t] < 0.05) --j0;
      const double dt = tr.rows[j][t] - tr.rows[j0][t];
      if (dt >= 0.05)
        f.peak_speed_mps = std::max(f.peak_speed_mps, std::abs(len(j, i) - len(j0, i)) / dt);
    }
  }
  for (int i = 1; i <= 6; ++i)
    f.final_error_m = std::max(f.final_error_m, std::abs(len(k_end, i) - 1.78122));
  f.ok = true;
  return f;
}

// The trace from 1 s before the take-over to `t_end` as CSV and an SVG plot in `out`.
void write_drill(const Rec& tr, const DrillFigures& f, double t_end, const fs::path& out) {
  fs::create_directories(out);
  const std::size_t t = tr.col("t_s"), st = tr.col("state");
  const double t0 = tr.rows[f.k_takeover][t] - 1.0;
  std::ofstream csv(out / "homing_trace.csv");
  for (std::size_t i = 0; i < tr.names.size(); ++i) csv << (i ? "," : "") << tr.names[i];
  csv << "\n";
  drivesim::nonrt::PlotPanel lengths{"strut lengths (feedback)", "t [s]", "length [m]", {}};
  drivesim::nonrt::PlotPanel valves{"valve commands sent", "t [s]", "command [-]", {}};
  drivesim::nonrt::PlotPanel states{
      "drivesim-daq state (1 relay, 2 homing, 3 parked)", "t [s]", "state", {}};
  for (int i = 1; i <= 6; ++i) {
    lengths.series.push_back({"strut " + std::to_string(i), {}, {}});
    valves.series.push_back({"strut " + std::to_string(i), {}, {}});
  }
  states.series.push_back({"state", {}, {}});
  for (const auto& row : tr.rows) {
    if (row[t] < t0 || row[t] > t_end) continue;
    for (std::size_t i = 0; i < row.size(); ++i) csv << (i ? "," : "") << row[i];
    csv << "\n";
    for (int i = 1; i <= 6; ++i) {
      auto& l = lengths.series[static_cast<std::size_t>(i - 1)];
      l.x.push_back(row[t]);
      l.y.push_back(row[tr.col("len_" + std::to_string(i) + "_m")]);
      const double v = row[tr.col("valve_" + std::to_string(i))];
      if (std::isfinite(v)) {
        auto& s = valves.series[static_cast<std::size_t>(i - 1)];
        s.x.push_back(row[t]);
        s.y.push_back(v);
      }
    }
    states.series[0].x.push_back(row[t]);
    states.series[0].y.push_back(row[st]);
  }
  char title[200];
  std::snprintf(title, sizeof title,
                "SIGSTOP drill: take-over %.1f ms after the core's last tick, parked %.3f s later, "
                "%.3f mm from neutral",
                f.takeover_delay_s * 1e3, f.park_s, f.final_error_m * 1e3);
  std::ofstream(out / "homing_trace.svg")
      << drivesim::nonrt::render_figure(title, {lengths, valves, states});
}

double log_time(const std::string& log, const std::string& what) {
  std::smatch m;
  if (!std::regex_search(log, m, std::regex("([0-9.]+) s: " + what))) return -1;
  return std::stod(m[1]);
}

TEST_F(DaqProcess, CoreStoppedTheBridgeHomesParksAndHoldsUntilTold) {
  // Stopped 11 s in (the lane change), continued 4 s later, told to resume 3 s after that.
  const Result r =
      sh(start_all(24, 26, true) +
         "sleep 11; kill -STOP $CORE; sleep 4; kill -CONT $CORE; sleep 3; " + daq_cli("--status") +
         " > " + p("status1.log") + " 2>&1; " + daq_cli("--resume") + " > " + p("resume.log") +
         " 2>&1; sleep 3; " + daq_cli("--status") + " > " + p("status2.log") + " 2>&1; wait");
  ASSERT_EQ(r.status, 0) << r.out << logs();
  const std::string daq = slurp(dir_ / "daq.log");
  const std::string status1 = slurp(dir_ / "status1.log"), status2 = slurp(dir_ / "status2.log");
  // The drill needs the stop to be what is taken over. A VM stall long enough for the core to
  // fault ("feedback lost") before it is taken over first, correctly, and the platform is
  // already parked when the stop comes: nothing to measure here then.
  const auto first = daq.find("took over (");
  ASSERT_NE(first, std::string::npos) << logs();
  if (daq.compare(first, 33, "took over (core heartbeat stalled") != 0)
    GTEST_SKIP() << "the core faulted before the stop (this VM stalled): "
                 << daq.substr(first, daq.find('\n', first) - first);
  // After SIGCONT the core ticks again, yet the platform stays parked: nobody said resume.
  EXPECT_NE(status1.find("drivesim-daq status: parked (reason: core heartbeat stalled)"),
            std::string::npos)
      << status1 << logs();
  EXPECT_NE(slurp(dir_ / "resume.log").find("resume taken"), std::string::npos)
      << slurp(dir_ / "resume.log");
  const double t_resume = log_time(daq, "operator resume");
  ASSERT_GT(t_resume, 0) << logs();

  const Rec tr = read_csv(p("daq_trace.csv"));
  ASSERT_GT(tr.rows.size(), 10000u) << logs();
  const DrillFigures f = drill_figures(tr, t_resume - 1e-3);
  ASSERT_TRUE(f.ok) << logs();
  // Held by the bridge from the park until the resume request, whatever the core did: parked
  // (or homing again for a moment, after a VM stall made the feedback lapse), never relaying.
  const std::size_t st = tr.col("state"), t = tr.col("t_s");
  std::size_t replans = 0;
  // (the log's times have 3 decimals: the request's own cycle is excluded)
  for (std::size_t k = f.k_park; k < tr.rows.size() && tr.rows[k][t] < t_resume - 1e-3; ++k) {
    ASSERT_GE(tr.rows[k][st], 2) << "at " << tr.rows[k][t] << " s" << logs();
    if (tr.rows[k][st] == 2 && tr.rows[k - 1][st] == 3) ++replans;
  }
  EXPECT_LT(f.final_error_m, 1e-3) << logs();
  EXPECT_LE(f.peak_speed_mps, 0.3) << logs();
  EXPECT_GE(f.lmin, 1.42) << logs();
  EXPECT_LE(f.lmax, 2.18) << logs();
  // No jolt: the take-over continues from the core's last command, and the homing moves the
  // valves smoothly.
  EXPECT_LT(f.takeover_step, 0.1) << logs();
  EXPECT_LT(f.max_valve_change, 0.1) << logs();
  // The resume: carried out only when the core is near. Whether it is depends on the core: one
  // that latched a fault on continuing (a limit breach from the rates across the stop) has homed
  // and parked itself and is near; one that ran on has PIDs wound up against the parked
  // platform, valve commands away from the bridge's, and the resume waits.
  const bool handed = daq.find("handed back to the core") != std::string::npos;
  std::smatch m;
  std::string resume_state = handed ? "handed back" : "?";
  if (!handed && std::regex_search(status2, m, std::regex(R"(resume pending \(([^)]*)\))")))
    resume_state = "pending: " + m[1].str();
  EXPECT_TRUE(handed || resume_state != "?") << status2 << logs();

  const fs::path out = fs::path(DRIVESIM_TEST_OUTPUT_DIR) / "daq-sigstop-drill";
  write_drill(tr, f, t_resume, out);
  std::printf(
      "[ figures ] SIGSTOP drill: take-over %.1f ms after the core's last tick, parked %.3f s "
      "later, final error %.3f mm, peak strut speed %.3f m/s (50 ms windows), valve step at the "
      "take-over %.4f, largest valve change per cycle while homing %.4f, struts %.4f … %.4f m, "
      "%zu re-plans while parked; resume: %s\n[ figures ] homing trace (CSV, SVG): %s\n",
      f.takeover_delay_s * 1e3, f.park_s, f.final_error_m * 1e3, f.peak_speed_mps, f.takeover_step,
      f.max_valve_change, f.lmin, f.lmax, replans, resume_state.c_str(), out.string().c_str());
}

TEST_F(DaqProcess, ResumeIsCarriedOutOnceTheCoreTicksNearThePark) {
  // The valve-command guard off (resume_valve_tolerance = 2): the hand-back waits only for the
  // core's heartbeat and its setpoints within 2 mm of the parked lengths (the car braking to a
  // stop brings the washout back to neutral); the step it makes is printed.
  write_daq("resume_valve_tolerance = 2\n");
  const Result r = sh(start_all(26, 28, true) +
                      "sleep 11; kill -STOP $CORE; sleep 3; kill -CONT $CORE; sleep 2; " +
                      daq_cli("--resume") + " > " + p("resume.log") + " 2>&1; sleep 8; " +
                      daq_cli("--status") + " > " + p("status.log") + " 2>&1; wait");
  ASSERT_EQ(r.status, 0) << r.out << logs();
  const std::string daq = slurp(dir_ / "daq.log");
  const double t_resume = log_time(daq, "operator resume");
  const double t_back = log_time(daq, "handed back to the core");
  ASSERT_GT(t_resume, 0) << logs();
  ASSERT_GT(t_back, 0) << logs();
  EXPECT_GE(t_back, t_resume) << logs();
  EXPECT_NE(slurp(dir_ / "status.log").find("resumes 1"), std::string::npos)
      << slurp(dir_ / "status.log");
  // Relayed again after the hand-back: pairs in state relay.
  const Rec tr = read_csv(p("daq_trace.csv"));
  std::size_t relayed = 0;
  for (const auto& row : tr.rows)
    if (row[tr.col("t_s")] > t_back + 0.1 && row[tr.col("state")] == 1 && row[tr.col("sent")] == 1)
      ++relayed;
  EXPECT_GT(relayed, 1000u) << logs();
  std::smatch m;
  ASSERT_TRUE(std::regex_search(
      daq, m, std::regex(R"(handed back to the core \(tick [0-9]+\), valve step ([0-9.]+))")))
      << logs();
  std::printf(
      "[ figures ] resume: handed back %.3f s after the request, valve step %s (the "
      "core's valve commands against the bridge's at that cycle)\n",
      t_back - t_resume, m[1].str().c_str());
}

TEST_F(DaqProcess, BridgeKilledTheRigSimWatchdogClosesTheValvesAndHolds) {
  const Result r = sh(start_all(20, 18, true) + "sleep 10; kill -KILL $DAQ; wait");
  ASSERT_EQ(r.status, 0) << r.out << logs();
  const std::string rs = slurp(dir_ / "rig_sim.log");
  EXPECT_NE(rs.find("watchdog: commands stopped, valves closed, holding"), std::string::npos)
      << logs();
  EXPECT_NE(slurp(dir_ / "core.log").find("fault feedback lost"), std::string::npos) << logs();
  // The rig-sim's trace from the hold on: valves closed, the struts stop and then only settle.
  const Rec tr = read_csv(p("trace.csv"));
  const std::size_t st = tr.col("state"), t = tr.col("t_s");
  std::size_t k0 = 0;
  while (k0 < tr.rows.size() && tr.rows[k0][st] != 3) ++k0;
  ASSERT_LT(k0, tr.rows.size()) << logs();
  double drift = 0, speed_after = 0, speed_at = 0;
  for (std::size_t k = k0; k < tr.rows.size(); ++k) {
    for (int i = 1; i <= 6; ++i) {
      const std::string n = std::to_string(i);
      ASSERT_EQ(tr.rows[k][tr.col("valve_" + n)], 0.0) << "valves closed";
      const double v = std::abs(tr.rows[k][tr.col("vel_" + n + "_mps")]);
      if (k == k0) speed_at = std::max(speed_at, v);
      if (tr.rows[k][t] > tr.rows[k0][t] + 0.2) {
        speed_after = std::max(speed_after, v);
        drift = std::max(drift, std::abs(tr.rows[k][tr.col("len_" + n + "_m")] -
                                         tr.rows[k0][tr.col("len_" + n + "_m")]));
      }
    }
  }
  const double hold_s = tr.rows.back()[t] - tr.rows[k0][t];
  EXPECT_GT(hold_s, 3.0) << logs();
  EXPECT_LT(speed_after, 0.01) << logs();  // settling, not moving: < 10 mm/s
  EXPECT_LT(drift, 0.005 + 0.01 * hold_s) << logs();
  std::printf(
      "[ figures ] bridge killed: valves closed at %.3f m/s; over the next %.1f s the "
      "struts moved up to %.2f mm, at most %.2f mm/s after 0.2 s\n",
      speed_at, hold_s, drift * 1e3, speed_after * 1e3);
}

TEST_F(DaqProcess, AfterTheWatchdogParkedANewBridgeWithClearFaultsHandsTheRigBack) {
  const std::string wait_seg = "w=0; while [ ! -e /dev/shm/drivesim." + instance_ +
                               ".core ] && [ $w -lt 200 ]; do sleep 0.05; w=$((w+1)); done; ";
  const std::string core = kBin + "/drivesim-core -q --config " + p("rig.toml") + " --instance " +
                           instance_ + " --duration 8 ";
  const std::string bridge =
      kBin + "/drivesim-daq -q -c " + p("daq.toml") + " --instance " + instance_ + " ";
  // First session: the core homes the rig and stops; the DAQ's watchdog parks it. Second session:
  // a new core and a bridge told to clear the DAQ's faults.
  const Result r = sh(
      kBin + "/drivesim-rig-sim -q -c " + p("rig_sim.toml") + " -d 20 > " + p("rig_sim.log") +
      " 2>&1 & " + core + "> " + p("core.log") + " 2>&1 & " + wait_seg + bridge + "> " +
      p("daq.log") + " 2>&1; wait $!; sleep 1; rm -f /dev/shm/drivesim." + instance_ + ".core; " +
      core + "> " + p("core2.log") + " 2>&1 & " + wait_seg + bridge + "--clear-faults > " +
      p("daq2.log") + " 2>&1 & " + kBin + "/drivesim record -q --instance " + instance_ +
      " --csv " + p("rec.csv") + " > " + p("record.log") + " 2>&1; wait");
  ASSERT_EQ(r.status, 0) << r.out << logs() << slurp(dir_ / "daq2.log");
  const std::string rs = slurp(dir_ / "rig_sim.log"), daq2 = slurp(dir_ / "daq2.log");
  const auto engaged = rs.find("watchdog: commands stopped, valves closed, holding");
  ASSERT_NE(engaged, std::string::npos) << logs();
  EXPECT_NE(rs.find("state: disabled", engaged), std::string::npos) << logs();
  EXPECT_NE(rs.find("state: enabled", engaged), std::string::npos) << logs();
  const auto hold = daq2.find("DAQ watchdog hold, faults 0x0004");
  ASSERT_NE(hold, std::string::npos) << daq2;
  EXPECT_NE(daq2.find("DAQ enabled, faults 0x0000", hold), std::string::npos) << daq2;
  // The second core homes and parks the rig through it (the first park was the watchdog's).
  const Rec rec = read_csv(p("rec.csv"));
  const std::vector<int> s = states(rec);
  EXPECT_TRUE(contains_in_order(s, {0, 1, 2})) << str(s) << logs() << daq2;
}

TEST(DaqPrograms, HelpVersionAndBadUsage) {
  for (const char* prog : {"drivesim-daq", "drivesim-rig-sim"}) {
    const Result h = sh(kBin + "/" + prog + " --help");
    EXPECT_EQ(h.status, 0) << prog;
    EXPECT_NE(h.out.find("usage: " + std::string(prog)), std::string::npos) << h.out;
    const Result v = sh(kBin + "/" + prog + " --version");
    EXPECT_EQ(v.status, 0);
    EXPECT_EQ(v.out.rfind(std::string(prog) + " 0.", 0), 0u) << v.out;
    const Result bad = sh(kBin + "/" + prog + " --duration banana");
    EXPECT_EQ(bad.status, 2);
    EXPECT_NE(bad.out.find("--help"), std::string::npos) << bad.out;
  }
  // A DAQ file with a misspelt key is refused naming file, line and key.
  char tmpl[] = "/tmp/drivesim-daq-XXXXXX";
  const fs::path d = mkdtemp(tmpl);
  std::ofstream(d / "bad.toml") << "[daq]\nplatform = \"" << kSrc
                                << "/config/platform/seed_6dof.toml\"\n[bus]\nbackend = \"sim\"\n"
                                   "socket = \"/tmp/a.can\"\npeer = \"/tmp/b.can\"\ndelay = 3\n";
  const Result bad = sh(kBin + "/drivesim-daq -c " + (d / "bad.toml").string());
  EXPECT_EQ(bad.status, 2) << bad.out;
  EXPECT_NE(bad.out.find("bad.toml:7:"), std::string::npos) << bad.out;
  EXPECT_NE(bad.out.find("bus.delay"), std::string::npos) << bad.out;
  // No core: a clear message, exit 1.
  std::ofstream(d / "ok.toml") << "[daq]\nplatform = \"" << kSrc
                               << "/config/platform/seed_6dof.toml\"\n[bus]\nbackend = \"sim\"\n"
                                  "socket = \""
                               << (d / "a.can").string() << "\"\npeer = \""
                               << (d / "b.can").string() << "\"\n";
  // A take-over key out of its range: refused naming the key (exit 2).
  std::ofstream(d / "range.toml") << "[daq]\nplatform = \"" << kSrc
                                  << "/config/platform/seed_6dof.toml\"\nheartbeat_timeout_ms = 0\n"
                                     "[bus]\nbackend = \"sim\"\nsocket = \"/tmp/a.can\"\n"
                                     "peer = \"/tmp/b.can\"\n";
  const Result range = sh(kBin + "/drivesim-daq -c " + (d / "range.toml").string());
  EXPECT_EQ(range.status, 2) << range.out;
  EXPECT_NE(range.out.find("range.toml:3:"), std::string::npos) << range.out;
  EXPECT_NE(range.out.find("daq.heartbeat_timeout_ms"), std::string::npos) << range.out;
  // The one-shot commands: no bridge running is exit 1 with a clear message; two at once, 2.
  const Result nobridge =
      sh(kBin + "/drivesim-daq --resume --instance nosuchdaq" + std::to_string(::getpid()));
  EXPECT_EQ(nobridge.status, 1) << nobridge.out;
  EXPECT_NE(nobridge.out.find("no running drivesim-daq"), std::string::npos) << nobridge.out;
  const Result both = sh(kBin + "/drivesim-daq --resume --safe-home");
  EXPECT_EQ(both.status, 2) << both.out;
  EXPECT_NE(both.out.find("exclude each other"), std::string::npos) << both.out;
  const Result nocore = sh(kBin + "/drivesim-daq -c " + (d / "ok.toml").string() +
                           " --instance nosuchcore" + std::to_string(::getpid()) + " --wait 0");
  EXPECT_EQ(nocore.status, 1) << nocore.out;
  EXPECT_NE(nocore.out.find("no running drivesim-core"), std::string::npos) << nocore.out;
  fs::remove_all(d);
}

}  // namespace
