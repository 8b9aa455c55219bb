// drivesim-daq and drivesim-rig-sim as processes on the simulated CAN bus, with drivesim-core
// (live, rig = "daq"), drivesim-driver and drivesim record: the platform homes from its end
// stops through the link, parks, resumes and follows the washout; the rig-sim killed → the
// core's supervisor holds with "feedback lost"; the core killed or stopped (SIGSTOP) → the
// rig-sim's own watchdog parks the platform at neutral. Phases are found in the recording and
// the logs; the only time bounds are generous ones against hangs.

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
#include "process.hpp"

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
    // from ever reaching RUN. 20 ms keeps the tests about the link, not about the VM.
    rig = std::regex_replace(rig, std::regex(R"(feedback_timeout_ms = 5\b)"),
                             "feedback_timeout_ms = 20");
    std::ofstream(dir_ / "rig.toml") << rig;
    const std::string platform = kSrc + "/config/platform/seed_6dof.toml";
    const std::string host_sock = (dir_ / "daq.can").string(),
                      dev_sock = (dir_ / "rig.can").string();
    std::ofstream(dir_ / "daq.toml")
        << "[daq]\nplatform = \"" << platform << "\"\n[bus]\nbackend = \"sim\"\nsocket = \""
        << host_sock << "\"\npeer = \"" << dev_sock << "\"\n";
    std::ofstream(dir_ / "rig_sim.toml") << "[rig_sim]\nplatform = \"" << platform
                                         << "\"\nstart = \"end_stops\"\n[bus]\nbackend = \"sim\"\n"
                                            "socket = \""
                                         << dev_sock << "\"\npeer = \"" << host_sock << "\"\n";
  }
  void TearDown() override {
    // Kept on failure, or when DRIVESIM_KEEP_TEST_DIR is set (to look at the traces).
    if (!HasFailure() && !std::getenv("DRIVESIM_KEEP_TEST_DIR")) fs::remove_all(dir_);
    fs::remove("/dev/shm/drivesim." + instance_ + ".core");
  }
  std::string p(const char* name) const { return (dir_ / name).string(); }
  // The shell lines starting each process in the background ($RS, $CORE, $DAQ hold their pids),
  // the core running for core_s, the rig-sim for rig_sim_s.
  std::string start_all(double core_s, double rig_sim_s, bool trace = false) const {
    const std::string wait_seg = "w=0; while [ ! -e /dev/shm/drivesim." + instance_ +
                                 ".core ] && [ $w -lt 200 ]; do sleep 0.05; w=$((w+1)); done; ";
    return kBin + "/drivesim-rig-sim -q -c " + p("rig_sim.toml") + " -d " +
           std::to_string(rig_sim_s) + (trace ? " --trace " + p("trace.csv") : std::string()) +
           " --rt-priority 70 > " + p("rig_sim.log") + " 2>&1 & RS=$!; " + kBin +
           "/drivesim-core --config " + p("rig.toml") + " --instance " + instance_ +
           " --duration " + std::to_string(core_s) + " > " + p("core.log") + " 2>&1 & CORE=$!; " +
           wait_seg + kBin + "/drivesim-daq -c " + p("daq.toml") + " --instance " + instance_ +
           " --rt-priority 75 > " + p("daq.log") + " 2>&1 & DAQ=$!; " + kBin +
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
  // The injected traffic: 3 datagrams that are not frames (the bus refuses them), 3 frames the
  // protocol refuses (wrong DLC, undeclared state, actuator out of range).
  EXPECT_NE(slurp(dir_ / "inject.log").find("3 garbage datagrams, 3 refusable frames"),
            std::string::npos)
      << slurp(dir_ / "inject.log");
  EXPECT_NE(daq.find("0 stale, 3 invalid, 0 unknown id"), std::string::npos) << logs();
  EXPECT_NE(daq.find("rx invalid 3,"), std::string::npos) << logs();
}

TEST_F(DaqProcess, CoreKilledTheRigSimWatchdogParksAtNeutral) {
  const Result r = sh(start_all(60, 18) + "sleep 9; kill -KILL $CORE; wait");
  ASSERT_EQ(r.status, 0) << r.out << logs();
  const std::string rs = slurp(dir_ / "rig_sim.log"), daq = slurp(dir_ / "daq.log");
  EXPECT_NE(daq.find("stopped (the core stopped)"), std::string::npos) << logs();
  EXPECT_NE(rs.find("watchdog engaged"), std::string::npos) << logs();
  EXPECT_NE(rs.find("parked at neutral by the watchdog"), std::string::npos) << logs();
  std::smatch m;
  ASSERT_TRUE(std::regex_search(
      rs, m,
      std::regex(
          R"(stopped \(duration\) after [0-9.]+ s: watchdog hold \(watchdog engaged, parked\), ([0-9.]+) mm from neutral)")))
      << logs();
  EXPECT_LT(std::stod(m[1]), 1.0) << logs();
}

TEST_F(DaqProcess, CoreStoppedTheBridgeSendsNothingAndTheRigSimWatchdogParks) {
  const Result r =
      sh(start_all(20, 18, true) + "sleep 11; kill -STOP $CORE; sleep 5; kill -CONT $CORE; wait");
  ASSERT_EQ(r.status, 0) << r.out << logs();
  const std::string rs = slurp(dir_ / "rig_sim.log"), daq = slurp(dir_ / "daq.log");
  EXPECT_NE(rs.find("parked at neutral by the watchdog"), std::string::npos) << logs();
  EXPECT_NE(rs.find("watchdog hold (watchdog engaged, parked)"), std::string::npos) << logs();
  std::smatch m;
  ASSERT_TRUE(
      std::regex_search(daq, m, std::regex(R"(\(([0-9]+) cycles without a new core tick\))")))
      << logs();
  EXPECT_GT(std::stoull(m[1]), 3000u) << logs();  // the 5 s the core was stopped
  // The core, continued, sees the DAQ's watchdog engaged in the feedback.
  const Rec rec = read_csv(p("rec.csv"));
  ASSERT_FALSE(rec.rows.empty()) << logs();
  EXPECT_EQ(static_cast<int>(rec.rows.back()[rec.col("daq_engaged")]), 1) << logs();

  // The homing trace: from the take-over the struts stay inside the stroke less the supervisor's
  // 20 mm limit margin, move no faster than the in-process chain does after an injected core
  // stall (docs/motion/chain.md: ≤ 0.27 m/s; the valves hold the core's last command for the
  // 50 ms before the take-over, then the park brakes and moves at the homing profile's 0.15 m/s),
  // and end at neutral (1.78122 m for the seed platform).
  const Rec tr = read_csv(p("trace.csv"));
  ASSERT_GT(tr.rows.size(), 1000u) << logs();
  const std::size_t eng = tr.col("engaged"), parked = tr.col("parked"), t = tr.col("t_s");
  std::size_t k0 = 0;
  while (k0 < tr.rows.size() && tr.rows[k0][eng] == 0) ++k0;
  ASSERT_LT(k0, tr.rows.size()) << logs();
  ASSERT_GT(k0, 0u);
  double v0 = 0, vmax = 0, lmin = 10, lmax = 0, step = 0, t_park = -1;
  for (int i = 1; i <= 6; ++i) {
    const std::string n = std::to_string(i);
    v0 = std::max(v0, std::abs(tr.rows[k0 - 1][tr.col("vel_" + n + "_mps")]));
    step = std::max(
        step, std::abs(tr.rows[k0][tr.col("valve_" + n)] - tr.rows[k0 - 1][tr.col("valve_" + n)]));
  }
  for (std::size_t k = k0; k < tr.rows.size(); ++k) {
    for (int i = 1; i <= 6; ++i) {
      const std::string n = std::to_string(i);
      vmax = std::max(vmax, std::abs(tr.rows[k][tr.col("vel_" + n + "_mps")]));
      lmin = std::min(lmin, tr.rows[k][tr.col("len_" + n + "_m")]);
      lmax = std::max(lmax, tr.rows[k][tr.col("len_" + n + "_m")]);
    }
    if (t_park < 0 && tr.rows[k][parked] != 0) t_park = tr.rows[k][t];
  }
  EXPECT_GE(lmin, 1.42) << logs();
  EXPECT_LE(lmax, 2.18) << logs();
  EXPECT_LE(vmax, 0.3) << logs();
  ASSERT_GT(t_park, 0) << logs();
  double err = 0;
  for (int i = 1; i <= 6; ++i)
    err = std::max(err,
                   std::abs(tr.rows.back()[tr.col("len_" + std::to_string(i) + "_m")] - 1.78122));
  EXPECT_LT(err, 1e-3) << logs();
  std::printf(
      "[ figures ] SIGSTOP drill: watchdog took over at %.3f s (strut speed %.3f m/s, "
      "largest valve step %.4f), parked %.3f s later, fastest strut %.3f m/s, struts "
      "%.4f … %.4f m, final error %.3f mm\n",
      tr.rows[k0][t], v0, step, t_park - tr.rows[k0][t], vmax, lmin, lmax, err * 1e3);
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
  const auto engaged = rs.find("watchdog engaged");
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
  const Result nocore = sh(kBin + "/drivesim-daq -c " + (d / "ok.toml").string() +
                           " --instance nosuchcore" + std::to_string(::getpid()) + " --wait 0");
  EXPECT_EQ(nocore.status, 1) << nocore.out;
  EXPECT_NE(nocore.out.find("no running drivesim-core"), std::string::npos) << nocore.out;
  fs::remove_all(d);
}

}  // namespace
