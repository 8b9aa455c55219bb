// drivesim-cab and drivesim-cab-emu as processes, with drivesim-core (live) and drivesim record:
// the scripted driver's inputs arrive in the core through the emulated encoders, the serial
// protocol on a pseudo-terminal and the calibration; the cab pulled (emulator killed) gives safe
// inputs in the core; plugged back (a new emulator on the same link) the inputs resume.
// No timing assertions beyond generous bounds: phases are found in the recording.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>
#include "process.hpp"

namespace fs = std::filesystem;

namespace {

using drivesim::test::Result;
using drivesim::test::sh;
using drivesim::test::slurp;

const std::string kBin = DRIVESIM_BIN_DIR;
const std::string kSrc = DRIVESIM_SOURCE_DIR;
const std::string kRig = kSrc + "/config/rig.toml";
const std::string kCab = kSrc + "/config/cab/seed_cab.toml";
const std::string kDemo = kSrc + "/config/scenarios/demo.toml";

constexpr double kSafeBrake = 0.3;                 // config/rig.toml io.safe_brake
constexpr double kAccelLsb = 1.0 / (3686 - 450);   // one accelerator count (seed calibration)
constexpr double kSteerLsb = 7.853982 / 20480;     // one steering count [rad]
constexpr double kDemoPeak = 45.0 * M_PI / 180.0;  // demo.toml's lane change: ±45°
// The wheel lags the driver's wanted angle by what the hands give against the reaction torque
// (≤ 8 N·m) and friction: ≤ (8 + 0.4) N·m / 200 N·m/rad, plus their damping while turning.
constexpr double kHandsTolerance = 0.08;  // [rad]

struct Row {
  double t, steer, throttle, brake;
  std::uint64_t fault, seq;
};

std::vector<Row> read_csv(const fs::path& p) {
  std::ifstream in(p);
  std::string line;
  std::getline(in, line);
  std::map<std::string, std::size_t> col;
  {
    std::stringstream hs(line);
    std::size_t i = 0;
    for (std::string c; std::getline(hs, c, ',');) col[c] = i++;
  }
  for (const char* n : {"t_s", "steer_wheel_rad", "throttle", "brake", "fault", "input_seq"})
    EXPECT_TRUE(col.count(n)) << n;
  std::vector<Row> rows;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ls(line);
    for (std::string c; std::getline(ls, c, ',');) f.push_back(c);
    if (f.size() != col.size()) continue;
    rows.push_back({std::stod(f[col["t_s"]]), std::stod(f[col["steer_wheel_rad"]]),
                    std::stod(f[col["throttle"]]), std::stod(f[col["brake"]]),
                    std::stoull(f[col["fault"]]), std::stoull(f[col["input_seq"]])});
  }
  return rows;
}

bool timed_out(const Row& r) { return (r.fault & 1u) != 0; }
bool safe(const Row& r) { return timed_out(r) && r.throttle == 0.0 && r.brake >= kSafeBrake; }

class CabProcess : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/drivesim-cab-XXXXXX";
    dir_ = mkdtemp(tmpl);
    instance_ = "cab" + std::to_string(::getpid());
  }
  void TearDown() override {
    fs::remove_all(dir_);
    fs::remove("/dev/shm/drivesim." + instance_ + ".core");
  }
  std::string logs() const {
    std::string s;
    for (const char* f : {"core.log", "emu.log", "emu2.log", "cab.log", "rec.log"})
      if (fs::exists(dir_ / f)) s += std::string("--- ") + f + "\n" + slurp(dir_ / f);
    return s;
  }
  // A bash script: core, emulator (demo script from 9.5 s: throttle 0.35, the lane change's
  // ±45° within the first 3 s), cab on the emulator's link, recorder; `middle` runs while they go.
  Result run(double core_s, const std::string& middle, const std::string& emu_flags = "") {
    const std::string d = dir_.string();
    std::ofstream(dir_ / "run.sh")
        << "set -u\n"
        << kBin << "/drivesim-core -q --config " << kRig << " --instance " << instance_
        << " --duration " << core_s << " > " << d << "/core.log 2>&1 & core=$!\n"
        << "emu() { " << kBin << "/drivesim-cab-emu " << emu_flags << " --noise 0 --start-at "
        << start_at_ << " --link " << d << "/cab.pty " << kCab << " " << scenario_ << " > " << d
        << "/$1.out 2> " << d << "/$1.log & }\n"
        << "emu emu; emu1=$!\n"
        << "w=0; while { [ ! -e /dev/shm/drivesim." << instance_ << ".core ] || [ ! -e " << d
        << "/cab.pty ]; } && [ $w -lt 200 ]; do sleep 0.05; w=$((w+1)); done\n"
        << kBin << "/drivesim-cab --instance " << instance_ << " --port " << d
        << "/cab.pty --backend termios " << kCab << " > " << d << "/cab.log 2>&1 & cab=$!\n"
        << kBin << "/drivesim record -q --instance " << instance_ << " --csv " << d << "/t.csv > "
        << d << "/rec.log 2>&1 & rec=$!\n"
        << middle << "\n"
        << "wait $core; echo core=$?\nwait $cab; echo cab=$?\nwait $rec; echo rec=$?\n"
        << "kill $(jobs -p) 2>/dev/null; wait\n";
    return sh("bash " + d + "/run.sh");
  }
  fs::path dir_;
  std::string instance_;
  std::string scenario_ = kDemo, start_at_ = "9.5";  // the emulator's driver in run()
};

TEST_F(CabProcess, ScriptedInputsArriveThenTheCoreGoesSafeWhenTheCabIsPulled) {
  const Result r = run(5, "sleep 2.5; kill -9 $emu1; wait $emu1 2>/dev/null");
  ASSERT_NE(r.out.find("core=0"), std::string::npos) << r.out << logs();
  EXPECT_NE(r.out.find("cab=0"), std::string::npos) << r.out << logs();
  EXPECT_NE(r.out.find("rec=0"), std::string::npos) << r.out << logs();
  // The emulator printed its pty, and the link pointed to it.
  EXPECT_EQ(slurp(dir_ / "emu.out").rfind("/dev/pts/", 0), 0u) << slurp(dir_ / "emu.out");
  const std::string cab_log = slurp(dir_ / "cab.log");
  EXPECT_NE(cab_log.find("cab link up"), std::string::npos) << cab_log;
  EXPECT_NE(cab_log.find("cab link lost"), std::string::npos) << cab_log;
  EXPECT_NE(cab_log.find("the core stopped"), std::string::npos) << cab_log;

  const std::vector<Row> rows = read_csv(dir_ / "t.csv");
  ASSERT_GT(rows.size(), 3000u) << logs();
  // The cab's phase: the rows the core ran on fresh input.
  const auto first =
      std::find_if(rows.begin(), rows.end(), [](const Row& x) { return !timed_out(x); });
  const auto last =
      std::find_if(rows.rbegin(), rows.rend(), [](const Row& x) { return !timed_out(x); });
  ASSERT_NE(first, rows.end()) << "no input from the cab reached the core\n" << logs();
  const std::size_t i0 = static_cast<std::size_t>(first - rows.begin());
  const std::size_t i1 = rows.size() - 1 - static_cast<std::size_t>(last - rows.rbegin());
  EXPECT_GT(i1 - i0, 1000u) << "about 2.5 s of cab input expected";
  double steer_max = -1e9, steer_min = 1e9;
  std::size_t fresh = 0;
  for (std::size_t i = i0; i <= i1; ++i) {
    const Row& x = rows[i];
    if (timed_out(x)) continue;  // a late input now and then on a loaded machine
    ++fresh;
    // The script holds the accelerator at 0.35 from 9.5 s on: within the encoder's resolution.
    EXPECT_LE(std::abs(x.throttle - 0.35), 0.5 * kAccelLsb + 1e-9) << "t = " << x.t;
    EXPECT_EQ(x.brake, 0.0) << "t = " << x.t;
    EXPECT_LE(std::abs(x.steer), kDemoPeak + kHandsTolerance) << "t = " << x.t;
    steer_max = std::max(steer_max, x.steer);
    steer_min = std::min(steer_min, x.steer);
    if (::testing::Test::HasFailure()) break;
  }
  EXPECT_GT(fresh, (i1 - i0) * 9 / 10);
  // The lane change: left to 45° (1.3 s in), then right (2.5 s in).
  EXPECT_GT(steer_max, kDemoPeak - kHandsTolerance);
  EXPECT_LT(steer_min, -0.3);
  // Quantised to whole counts of the steering encoder (noise off): angle / LSB is an integer.
  const double q = rows[i0 + (i1 - i0) / 2].steer / kSteerLsb;
  EXPECT_NEAR(q, std::round(q), 1e-3);
  // Cab gone: every row after its last input is on safe inputs, for the rest of the run.
  EXPECT_GT(rows.size() - 1 - i1, 1000u) << "the emulator was killed 2.5 s before the end";
  for (std::size_t i = i1 + 1; i < rows.size(); ++i) {
    ASSERT_TRUE(safe(rows[i])) << "t = " << rows[i].t << " fault " << rows[i].fault << " throttle "
                               << rows[i].throttle << " brake " << rows[i].brake;
    ASSERT_EQ(rows[i].seq, rows[i1].seq) << "nothing new went into the ring";
  }
}

TEST_F(CabProcess, CablePulledAndPutBackResumesTheInputs) {
  const Result r = run(8, "sleep 2; kill -9 $emu1; wait $emu1 2>/dev/null; sleep 1.5; emu emu2");
  ASSERT_NE(r.out.find("core=0"), std::string::npos) << r.out << logs();
  EXPECT_NE(r.out.find("cab=0"), std::string::npos) << r.out << logs();
  const std::string cab_log = slurp(dir_ / "cab.log");
  EXPECT_NE(cab_log.find("2 connect(s), 1 hang-up(s)"), std::string::npos) << cab_log;

  const std::vector<Row> rows = read_csv(dir_ / "t.csv");
  ASSERT_GT(rows.size(), 5000u) << logs();
  // Phases: input, safe (the gap), input again.
  std::vector<std::pair<bool, std::size_t>> runs;  // (fresh input, rows)
  for (const Row& x : rows) {
    const bool in = !timed_out(x);
    if (runs.empty() || runs.back().first != in) runs.push_back({in, 0});
    ++runs.back().second;
  }
  // Long runs only (a single late tick on a loaded machine is not a phase).
  std::vector<std::pair<bool, std::size_t>> phases;
  for (const auto& p : runs)
    if (p.second >= 200) {
      if (!phases.empty() && phases.back().first == p.first)
        phases.back().second += p.second;
      else
        phases.push_back(p);
    }
  std::string shape;
  for (const auto& p : phases)
    shape += (p.first ? "input " : "safe ") + std::to_string(p.second) + "; ";
  // [safe before the cab connected], input, safe, input [, safe after the emulator's end]
  std::size_t k = phases.size() && !phases[0].first ? 1 : 0;
  ASSERT_GE(phases.size(), k + 3) << shape << logs();
  EXPECT_TRUE(phases[k].first && !phases[k + 1].first && phases[k + 2].first) << shape;
  EXPECT_GT(phases[k + 1].second, 1000u) << shape << "(the cable was out for 1.5 s)\n" << logs();
  EXPECT_GT(phases[k + 2].second, 300u) << shape << logs();
  // In the gap the core applied safe inputs; after it the script's throttle is back.
  std::size_t at = 0;
  for (std::size_t p = 0; p < k + 1; ++p) at += phases[p].second;
  std::size_t checked = 0;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (!timed_out(rows[i]) && i > at + phases[k + 1].second) {
      EXPECT_LE(std::abs(rows[i].throttle - 0.35), 0.5 * kAccelLsb + 1e-9) << "t = " << rows[i].t;
      if (++checked > 500) break;
    } else if (timed_out(rows[i])) {
      ASSERT_TRUE(safe(rows[i])) << "t = " << rows[i].t;
    }
  }
  EXPECT_GT(checked, 100u) << shape << logs();
}

TEST_F(CabProcess, HostKilledTheCabsWatchdogStopsTheMotorAndANewHostTakesOver) {
  // drivesim-cab killed: the emulated firmware's 50 ms host watchdog ramps the motor to zero;
  // the core goes to safe inputs; a new drivesim-cab takes over the dead one's ring claim and
  // the same (still running) cab.
  const std::string d = dir_.string();
  const Result r =
      run(6,
          "sleep 1.2; kill -9 $cab; wait $cab 2>/dev/null; sleep 1.5; " + kBin +
              "/drivesim-cab -q --instance " + instance_ + " --port " + d +
              "/cab.pty --backend termios " + kCab + " > " + d + "/cab2.log 2>&1 & cab=$!",
          "-v");
  ASSERT_NE(r.out.find("core=0"), std::string::npos) << r.out << logs();
  EXPECT_NE(r.out.find("cab=0"), std::string::npos) << r.out << logs() << slurp(dir_ / "cab2.log");
  const std::vector<Row> rows = read_csv(dir_ / "t.csv");
  ASSERT_GT(rows.size(), 4000u) << logs();
  std::vector<std::pair<bool, std::size_t>> phases;  // (fresh input, rows), runs of ≥ 200 rows
  for (const Row& x : rows) {
    const bool in = !timed_out(x);
    if (phases.empty() || phases.back().first != in) phases.push_back({in, 0});
    ++phases.back().second;
  }
  std::erase_if(phases, [](const auto& p) { return p.second < 200; });
  std::string shape;
  for (const auto& p : phases)
    shape += (p.first ? "input " : "safe ") + std::to_string(p.second) + "; ";
  const std::size_t k = !phases.empty() && !phases[0].first ? 1 : 0;
  ASSERT_GE(phases.size(), k + 3) << shape << logs();
  EXPECT_TRUE(phases[k].first && !phases[k + 1].first && phases[k + 2].first) << shape;
  for (const Row& x : rows)
    if (timed_out(x)) {
      ASSERT_TRUE(safe(x)) << "t = " << x.t;
    }
  // The emulator's status lines (-v, one a second): the motor at zero on the host timeout.
  std::istringstream el(slurp(dir_ / "emu.log"));
  bool watchdog = false;
  for (std::string line; std::getline(el, line);) {
    const auto at = line.find(", motor ");
    if (at == std::string::npos || line.find("(host timeout)") == std::string::npos) continue;
    watchdog |= std::abs(std::stod(line.substr(at + 8))) < 0.01;
  }
  EXPECT_TRUE(watchdog) << slurp(dir_ / "emu.log");
}

TEST_F(CabProcess, TheTorqueLimitHoldsAndASignalRampsItToZero) {
  // A cab file limiting the torque to 0.5 N·m: the core's reaction torque in the lane change is
  // larger, the emulator never receives more; SIGTERM to drivesim-cab ramps the torque to zero
  // and leaves the motor disabled.
  std::string text = slurp(kCab);
  text.replace(text.find("max_nm = 8.0"), 12, "max_nm = 0.5");
  const std::string cab = (dir_ / "limited.toml").string(), d = dir_.string();
  std::ofstream(cab) << text;
  std::ofstream(dir_ / "run.sh")
      << kBin << "/drivesim-core -q --config " << kRig << " --instance " << instance_
      << " --duration 4 > " << d << "/core.log 2>&1 & core=$!\n"
      << kBin << "/drivesim-cab-emu --start-at 9.5 --link " << d << "/cab.pty " << cab << " "
      << kDemo << " > " << d << "/emu.out 2> " << d << "/emu.log & emu=$!\n"
      << "w=0; while { [ ! -e /dev/shm/drivesim." << instance_ << ".core ] || [ ! -e " << d
      << "/cab.pty ]; } && [ $w -lt 200 ]; do sleep 0.05; w=$((w+1)); done\n"
      << kBin << "/drivesim-cab --instance " << instance_ << " --port " << d
      << "/cab.pty --backend termios " << cab << " > " << d << "/cab.log 2>&1 & cab=$!\n"
      << kBin << "/drivesim record -q --instance " << instance_ << " --csv " << d << "/t.csv > "
      << d << "/rec.log 2>&1 &\n"
      << "sleep 3; kill -TERM $cab; wait $cab; echo cab=$?; sleep 0.2; kill -TERM $emu; wait $emu; "
         "echo emu=$?; wait\n";
  const Result r = sh("bash " + d + "/run.sh");
  EXPECT_NE(r.out.find("cab=0"), std::string::npos) << r.out << logs();
  EXPECT_NE(r.out.find("emu=0"), std::string::npos) << r.out << logs();
  EXPECT_NE(slurp(dir_ / "cab.log").find("signalled; ramping the torque to zero"),
            std::string::npos)
      << logs();
  // What the core asked for: more than the limit at some point of the lane change.
  std::ifstream in(dir_ / "t.csv");
  std::string line;
  std::getline(in, line);
  std::size_t col = 0, i = 0;
  for (std::stringstream hs(line); std::getline(hs, line, ',');) {
    if (line == "steering_torque_nm") col = i;
    ++i;
  }
  ASSERT_GT(col, 0u);
  double core_max = 0;
  while (std::getline(in, line)) {
    std::stringstream ls(line);
    std::string cell;
    for (std::size_t c = 0; c <= col; ++c) std::getline(ls, cell, ',');
    core_max = std::max(core_max, std::abs(std::stod(cell)));
  }
  EXPECT_GT(core_max, 1.0) << "the lane change should ask for more than 0.5 N·m";
  // What reached the cab: never more than the limit; the last command zero, motor disabled.
  const std::string emu = slurp(dir_ / "emu.log");
  const auto at = emu.find("torque commands: largest ");
  ASSERT_NE(at, std::string::npos) << emu;
  const double largest = std::stod(emu.substr(at + 25));
  EXPECT_LE(largest, 0.5 + 1e-3) << emu;
  EXPECT_GT(largest, 0.4) << emu;
  EXPECT_NE(emu.find("last 0 N·m (motor disabled)"), std::string::npos) << emu;
}

TEST_F(CabProcess, ACoreThatStallsGetsTheTorqueRampedToZeroUntilItIsBack) {
  // SIGSTOP the core for 2 s: its state stops advancing, drivesim-cab ramps the torque to zero
  // and disables the motor (the cab still hears from the host: no host timeout), then follows the
  // core again after SIGCONT.
  const Result r = run(6, "sleep 1.5; kill -STOP $core; sleep 2; kill -CONT $core", "-v");
  ASSERT_NE(r.out.find("core=0"), std::string::npos) << r.out << logs();
  EXPECT_NE(r.out.find("cab=0"), std::string::npos) << r.out << logs();
  const std::string cab_log = slurp(dir_ / "cab.log");
  const auto stale = cab_log.find("the core's state is stale");
  ASSERT_NE(stale, std::string::npos) << cab_log;
  EXPECT_NE(cab_log.find("the core's state is fresh again", stale), std::string::npos) << cab_log;
  // The emulator's status lines: one with the motor at zero without a host timeout (the stall),
  // and one after it with torque again.
  std::istringstream el(slurp(dir_ / "emu.log"));
  int phase = 0;  // 0: before the stall, 1: seen it at zero, 2: torque again
  for (std::string line; std::getline(el, line);) {
    const auto at = line.find(", motor ");
    if (at == std::string::npos || line.find("(host timeout)") != std::string::npos) continue;
    const std::string num = line.substr(at + 8);
    char* end = nullptr;
    const double v = std::strtod(num.c_str(), &end);
    if (end == num.c_str()) {
      ADD_FAILURE() << "no motor torque in the emulator's line: " << line;
      continue;
    }
    const double nm = std::abs(v);
    // At zero: the command ramped to 0 and the motor's lag decayed (≈ 1e-70 N·m a second on).
    if (phase == 0 && nm < 1e-6)
      phase = 1;
    else if (phase == 1 && nm > 1e-3)
      phase = 2;
  }
  EXPECT_EQ(phase, 2) << slurp(dir_ / "emu.log");
}

TEST_F(CabProcess, GarbageOnTheLineIsRefusedWithoutLosingAnInput) {
  // The emulator writes random bytes and a corrupted frame after every 7th cycle: drivesim-cab
  // counts and logs them, loses no good frame, and the core never sees anything but the script.
  const Result r = run(4, "sleep 2.5; kill -TERM $emu1; wait $emu1", "--garbage-every 7");
  ASSERT_NE(r.out.find("core=0"), std::string::npos) << r.out << logs();
  EXPECT_NE(r.out.find("cab=0"), std::string::npos) << r.out << logs();
  const std::string emu = slurp(dir_ / "emu.log"), cab = slurp(dir_ / "cab.log");
  EXPECT_NE(emu.find("garbage burst(s) injected"), std::string::npos) << emu;
  EXPECT_NE(cab.find("bad frame(s) refused (last: "), std::string::npos) << cab;
  EXPECT_NE(cab.find(" 0 frame(s) lost in sequence gaps"), std::string::npos) << cab;
  const std::vector<Row> rows = read_csv(dir_ / "t.csv");
  std::size_t fresh = 0;
  for (const Row& x : rows) {
    if (timed_out(x)) continue;
    ++fresh;
    ASSERT_LE(std::abs(x.throttle - 0.35), 0.5 * kAccelLsb + 1e-9) << "t = " << x.t;
    ASSERT_LE(std::abs(x.steer), kDemoPeak + kHandsTolerance) << "t = " << x.t;
    ASSERT_EQ(x.brake, 0.0) << "t = " << x.t;
  }
  EXPECT_GT(fresh, 1500u) << logs();
}

TEST_F(CabProcess, TheCabsEstopLatchesInTheCoreAndLightsThePanel) {
  // A script pressing the e-stop button after 1.5 s: the core latches it (fault bit 2) and applies
  // safe inputs while the cab is still sending; the panel's rig e-stop lamp comes on.
  scenario_ = (dir_ / "estop.toml").string();
  start_at_ = "0";
  std::ofstream(scenario_) << "[scenario]\nname = \"cab e-stop\"\nduration_s = 10.0\n"
                              "[driver]\nkind = \"script\"\nrate_hz = 500\n"
                              "[[driver.point]]\nt_s = 0.0\nthrottle = 0.3\n"
                              "[[driver.point]]\nt_s = 1.5\nthrottle = 0.3\nestop = true\n";
  const Result r = run(4, "sleep 3; kill -TERM $emu1; wait $emu1", "-v");
  ASSERT_NE(r.out.find("core=0"), std::string::npos) << r.out << logs();
  const std::vector<Row> rows = read_csv(dir_ / "t.csv");
  const auto first =
      std::find_if(rows.begin(), rows.end(), [](const Row& x) { return x.fault & 4u; });
  ASSERT_NE(first, rows.end()) << "no e-stop latched\n" << logs();
  std::size_t before = 0;
  for (auto it = rows.begin(); it != first; ++it)
    if (!timed_out(*it)) {
      ++before;
      EXPECT_LE(std::abs(it->throttle - 0.3), 0.5 * kAccelLsb + 1e-9) << "t = " << it->t;
    }
  EXPECT_GT(before, 300u) << "the script's throttle before the button";
  for (auto it = first; it != rows.end(); ++it) {
    ASSERT_TRUE(it->fault & 4u) << "latched: t = " << it->t;
    ASSERT_EQ(it->throttle, 0.0) << "t = " << it->t;
    ASSERT_GE(it->brake, kSafeBrake) << "t = " << it->t;
  }
  // The emulator's status lines: the panel's lamps with the rig e-stop lamp (bit 9, 0x200).
  std::istringstream el(slurp(dir_ / "emu.log"));
  bool lamp = false;
  for (std::string line; std::getline(el, line);) {
    const auto at = line.find("lamps 0x");
    if (at != std::string::npos)
      lamp |= (std::stoul(line.substr(at + 8), nullptr, 16) & 0x200u) != 0;
  }
  EXPECT_TRUE(lamp) << slurp(dir_ / "emu.log");
}

TEST_F(CabProcess, ClosedLoopVirtualDriverReadsTheCoresStateThroughTheEmulator) {
  // The emulator's virtual driver reads the vehicle state from the core's seqlock (same machine)
  // and drives it through the encoders and the link: the car pulls away under its throttle.
  const std::string sc = kSrc + "/config/scenarios/city-stop-and-go.toml", d = dir_.string();
  std::ofstream(dir_ / "run.sh")
      << kBin << "/drivesim-core -q --config " << kRig << " --scenario " << sc << " --instance "
      << instance_ << " --duration 5 > " << d << "/core.log 2>&1 & core=$!\n"
      << "w=0; while [ ! -e /dev/shm/drivesim." << instance_
      << ".core ] && [ $w -lt 200 ]; do sleep 0.05; w=$((w+1)); done\n"
      << kBin << "/drivesim-cab-emu -q --instance " << instance_ << " --link " << d << "/cab.pty "
      << kCab << " " << sc << " > " << d << "/emu.out 2> " << d << "/emu.log & emu=$!\n"
      << "w=0; while [ ! -e " << d
      << "/cab.pty ] && [ $w -lt 200 ]; do sleep 0.05; w=$((w+1)); done\n"
      << kBin << "/drivesim-cab -q --instance " << instance_ << " --port " << d
      << "/cab.pty --backend termios " << kCab << " > " << d << "/cab.log 2>&1 & cab=$!\n"
      << kBin << "/drivesim record -q --instance " << instance_ << " --csv " << d << "/t.csv > "
      << d << "/rec.log 2>&1 & rec=$!\n"
      << "sleep 1; " << kBin << "/drivesim-cab -q --instance " << instance_ << " --port " << d
      << "/nowhere " << kCab << "; echo second=$?\n"
      << "wait $core; echo core=$?\nwait $emu; echo emu=$?\nwait $cab; echo cab=$?\nwait $rec; "
         "echo rec=$?\n";
  const Result r = sh("bash " + d + "/run.sh");
  ASSERT_NE(r.out.find("core=0"), std::string::npos) << r.out << logs();
  EXPECT_NE(r.out.find("emu=0"), std::string::npos) << r.out << logs();
  EXPECT_NE(r.out.find("cab=0"), std::string::npos) << r.out << logs();
  // A second producer is refused while the first is alive.
  EXPECT_NE(r.out.find("second=1"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("already has a live producer"), std::string::npos) << r.out;
  std::ifstream in(dir_ / "t.csv");
  std::string line;
  std::getline(in, line);
  std::size_t speed_col = 0, i = 0;
  for (std::stringstream hs(line); std::getline(hs, line, ',');) {
    if (line == "speed_mps") speed_col = i;
    ++i;
  }
  ASSERT_GT(speed_col, 0u);
  const std::vector<Row> rows = read_csv(dir_ / "t.csv");
  ASSERT_GT(rows.size(), 3000u) << logs();
  std::size_t fresh = 0, throttle = 0;
  for (const Row& x : rows) {
    fresh += !timed_out(x);
    throttle += !timed_out(x) && x.throttle > 0.02;
  }
  EXPECT_GT(fresh, rows.size() / 2) << logs();
  EXPECT_GT(throttle, rows.size() / 3);
  // The last row's speed: the driver's target is 12 m/s; after a few seconds well under way.
  std::ifstream again(dir_ / "t.csv");
  std::string last, cur;
  while (std::getline(again, cur)) last = cur;
  std::stringstream ls(last);
  std::string cell;
  for (std::size_t c = 0; c <= speed_col; ++c) std::getline(ls, cell, ',');
  EXPECT_GT(std::stod(cell), 3.0) << last;
}

TEST_F(CabProcess, HelpUsageAndConfigurationErrors) {
  const Result help = sh(kBin + "/drivesim-cab --help");
  EXPECT_EQ(help.status, 0);
  for (const char* o : {"--instance", "--wait", "--port", "--backend", "--duration", "--no-torque",
                        "--verbose", "--quiet", "--help", "--version", "CAB_FILE"})
    EXPECT_NE(help.out.find(o), std::string::npos) << o;
  const Result ehelp = sh(kBin + "/drivesim-cab-emu --help");
  EXPECT_EQ(ehelp.status, 0);
  for (const char* o :
       {"--link", "--port", "--backend", "--baud", "--instance", "--wait", "--start-at",
        "--duration", "--loop", "--noise", "--seed", "--hands-off", "--garbage-every", "--verbose",
        "--quiet", "--help", "--version", "SCENARIO"})
    EXPECT_NE(ehelp.out.find(o), std::string::npos) << o;

  Result r = sh(kBin + "/drivesim-cab --frobnicate " + kCab);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.out.find("unknown option --frobnicate"), std::string::npos) << r.out;
  r = sh(kBin + "/drivesim-cab --backend usb " + kCab);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.out.find("not termios or libserialport"), std::string::npos) << r.out;
  r = sh(kBin + "/drivesim-cab");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.out.find("CAB_FILE"), std::string::npos) << r.out;
  // A bad cab file is refused naming the file, line and key, before anything is touched.
  std::string text = slurp(kCab);
  text.replace(text.find("max_nm = 8.0"), 12, "max_nm = 80");
  std::ofstream(dir_ / "bad.toml") << text;
  r = sh(kBin + "/drivesim-cab " + (dir_ / "bad.toml").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.out.find("bad.toml:"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("host.torque.max_nm"), std::string::npos) << r.out;
  // No core: exit 1 naming the instance.
  r = sh(kBin + "/drivesim-cab -q --wait 0 --instance " + instance_ + " " + kCab);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("no running drivesim-core for instance '" + instance_ + "'"),
            std::string::npos)
      << r.out;
  // The emulator: a closed-loop scenario needs the core's state.
  r = sh(kBin + "/drivesim-cab-emu " + kCab + " " + kSrc +
         "/config/scenarios/city-stop-and-go.toml");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.out.find("needs the vehicle state"), std::string::npos) << r.out;
  r = sh(kBin + "/drivesim-cab-emu --port /dev/null --link x " + kCab + " " + kDemo);
  EXPECT_EQ(r.status, 2);
  r = sh(kBin + "/drivesim-cab-emu --start-at 30 " + kCab + " " + kDemo);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.out.find("past the scenario's end"), std::string::npos) << r.out;
  // A scripted run on its own (no core needed) ends with the scenario and removes its link.
  r = sh(kBin + "/drivesim-cab-emu -q --duration 0.3 --link " + (dir_ / "l").string() + " " + kCab +
         " " + kDemo);
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(r.out.rfind("/dev/pts/", 0), 0u) << r.out;
  EXPECT_FALSE(fs::is_symlink(dir_ / "l"));
  // --link never replaces a file that is not a symlink.
  std::ofstream(dir_ / "file") << "x";
  r = sh(kBin + "/drivesim-cab-emu -q --duration 0.1 --link " + (dir_ / "file").string() + " " +
         kCab + " " + kDemo);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("is not a symlink"), std::string::npos) << r.out;
}

}  // namespace
