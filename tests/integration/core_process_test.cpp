// Whole processes: drivesim-core live and stepped, with drivesim-driver and drivesim record.
// No timing assertions: only counts, exit codes and file contents.

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "drivesim/latency/report.hpp"
#include "drivesim/nonrt/core_attach.hpp"
#include "drivesim/shm/core_segment.hpp"
#include "drivesim/shm/operator.hpp"
#include "process.hpp"

namespace fs = std::filesystem;

namespace {

using drivesim::test::Result;
using drivesim::test::sh;
using drivesim::test::slurp;

const std::string kBin = DRIVESIM_BIN_DIR;
const std::string kSrc = DRIVESIM_SOURCE_DIR;
const std::string kRig = kSrc + "/config/rig.toml";

std::size_t count_lines(const std::string& s) {
  std::size_t n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

// Shell: wait (up to 10 s) until the core of `instance` has created its segment, so a test never
// races the core's start-up with a fixed sleep.
std::string wait_for_segment(const std::string& instance) {
  return "w=0; while [ ! -e /dev/shm/drivesim." + instance +
         ".core ] && [ $w -lt 200 ]; do sleep 0.05; w=$((w+1)); done; ";
}

class CoreProcess : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/drivesim-it-XXXXXX";
    dir_ = mkdtemp(tmpl);
    instance_ = "it" + std::to_string(::getpid());
  }
  void TearDown() override {
    fs::remove_all(dir_);
    fs::remove("/dev/shm/drivesim." + instance_ + ".core");
  }
  fs::path dir_;
  std::string instance_;
};

TEST_F(CoreProcess, SteppedRunIsDeterministicAcrossProcesses) {
  const std::string base = kBin + "/drivesim-core -q --config " + kRig + " --instance " +
                           instance_ + " --stepped --duration 6 --telemetry-csv ";
  const Result a = sh(base + (dir_ / "a.csv").string());
  ASSERT_EQ(a.status, 0) << a.out;
  const Result b = sh(base + (dir_ / "b.csv").string());
  ASSERT_EQ(b.status, 0) << b.out;
  const std::string ca = slurp(dir_ / "a.csv"), cb = slurp(dir_ / "b.csv");
  EXPECT_EQ(count_lines(ca), 6001u);  // header + one row per 1 ms tick
  EXPECT_EQ(ca, cb);
}

TEST_F(CoreProcess, PlotDrawsATelemetryCsvAndRefusesABadOne) {
  const fs::path csv = dir_ / "t.csv";
  ASSERT_EQ(sh(kBin + "/drivesim-core -q --config " + kRig + " --instance " + instance_ +
               " --stepped --duration 3 --telemetry-csv " + csv.string())
                .status,
            0);
  const Result r = sh(kBin + "/drivesim plot " + csv.string());
  ASSERT_EQ(r.status, 0) << r.out;
  const std::string svg = slurp(dir_ / "t.svg");
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  std::size_t paths = 0;
  for (auto p = svg.find("<path"); p != std::string::npos; p = svg.find("<path", p + 1)) ++paths;
  // path, speed, 2 steering, 2 accelerations, 2 pedals, 3 platform pose, 2 lateral cue, 2 timing
  EXPECT_EQ(paths, 15u);
  EXPECT_EQ(svg.find("nan"), std::string::npos);
  std::ofstream(dir_ / "bad.csv") << "t_s,x_m\n0,1\n0.001,oops\n";
  const Result bad = sh(kBin + "/drivesim plot " + (dir_ / "bad.csv").string());
  EXPECT_EQ(bad.status, 1);
  EXPECT_NE(bad.out.find("bad.csv:3: column 'x_m': 'oops' is not a number"), std::string::npos)
      << bad.out;
}

TEST_F(CoreProcess, VehicleInfoPrintsTheKeyFiguresAsJson) {
  const Result st =
      sh(kBin + "/drivesim vehicle-info --vehicle " + kSrc + "/config/vehicles/acura_tsx.toml");
  ASSERT_EQ(st.status, 0) << st.out;
  // The single-track file is built from the measured car: 3.6 deg/g.
  const auto at = st.out.find("\"understeer_gradient_deg_per_g\": ");
  ASSERT_NE(at, std::string::npos) << st.out;
  EXPECT_NEAR(std::stod(st.out.substr(at + 33)), 3.6, 0.01) << st.out;
  const Result lm = sh(kBin + "/drivesim vehicle-info --vehicle " + kSrc +
                       "/config/vehicles/acura_tsx_lumped16.toml");
  ASSERT_EQ(lm.status, 0) << lm.out;
  for (const char* k :
       {"mass_kg", "a_m", "b_m", "wheelbase_m", "iz_kgm2", "track_front_m", "track_rear_m",
        "cornering_stiffness_front_Nprad", "cornering_stiffness_rear_Nprad", "steering_ratio",
        "understeer_gradient_radpmps2"}) {
    EXPECT_NE(lm.out.find(std::string("\"") + k + "\": "), std::string::npos) << k << lm.out;
  }
  EXPECT_NE(lm.out.find("\"mass_kg\": 1619,"), std::string::npos) << lm.out;
  EXPECT_NE(lm.out.find("\"track_front_m\": 1.56,"), std::string::npos) << lm.out;
  // The measured car's understeer gradient from each full model's effective stiffnesses.
  for (const char* f : {"acura_tsx_lumped16.toml", "acura_tsx_multibody14.toml"}) {
    const Result v =
        sh(kBin + "/drivesim vehicle-info --vehicle " + kSrc + "/config/vehicles/" + f);
    ASSERT_EQ(v.status, 0) << v.out;
    const auto k = v.out.find("\"understeer_gradient_deg_per_g\": ");
    ASSERT_NE(k, std::string::npos) << v.out;
    EXPECT_NEAR(std::stod(v.out.substr(k + 33)), 3.6, 0.15 * 3.6) << f << v.out;
  }
  const Result bad = sh(kBin + "/drivesim vehicle-info --vehicle " + kRig);
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.out.find("missing required table [vehicle]"), std::string::npos) << bad.out;
}

TEST_F(CoreProcess, BadConfigurationIsRefusedNamingFileLineAndKey) {
  std::ofstream(dir_ / "threads.toml") << "[thread.core]\npriority = 80\nperiod_us = 5\n";
  fs::copy(kSrc + "/config/vehicles", dir_ / "vehicles");
  std::ofstream(dir_ / "rig.toml") << "[rig]\nname='x'\nthreads='threads.toml'\n"
                                      "vehicle='vehicles/acura_tsx.toml'\n";
  const Result r =
      sh(kBin + "/drivesim-core --config " + (dir_ / "rig.toml").string() + " --duration 1");
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_NE(r.out.find("threads.toml:3:"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("thread.core.period_us"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists("/dev/shm/drivesim." + instance_ + ".core"));
}

TEST_F(CoreProcess, UsageErrorsExitTwoWithAHint) {
  const Result r = sh(kBin + "/drivesim-core --duration banana");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.out.find("--help"), std::string::npos) << r.out;
  EXPECT_EQ(sh(kBin + "/drivesim-core --help").status, 0);
  EXPECT_EQ(sh(kBin + "/drivesim frobnicate").status, 2);
  // Every program names itself and the project's version.
  for (const char* prog : {"drivesim-core", "drivesim-driver", "drivesim"}) {
    const Result v = sh(kBin + "/" + prog + " --version");
    EXPECT_EQ(v.status, 0) << prog;
    EXPECT_EQ(v.out.rfind(std::string(prog) + " 0.", 0), 0u) << v.out;
  }
  // drivesim offline refuses bad options and files before it writes anything.
  const Result no_out =
      sh(kBin + "/drivesim offline --scenario " + kSrc + "/config/scenarios/demo.toml");
  EXPECT_EQ(no_out.status, 2);
  EXPECT_NE(no_out.out.find("--out DIR is required"), std::string::npos) << no_out.out;
  const Result bad_fault =
      sh(kBin + "/drivesim offline --out " + (dir_ / "x").string() + " --fault boom@3");
  EXPECT_EQ(bad_fault.status, 2);
  EXPECT_NE(bad_fault.out.find("'boom' is not a fault kind"), std::string::npos) << bad_fault.out;
  EXPECT_FALSE(fs::exists(dir_ / "x"));
}

// drivesim offline: the columns, decimation, the summary line, and a fault that parks.
TEST_F(CoreProcess, OfflineWritesTheTelemetryContractAndParksOnAFault) {
  const fs::path out = dir_ / "off";
  const Result r =
      sh(kBin + "/drivesim offline --config " + kRig + " --scenario " + kSrc +
         "/config/scenarios/j-turn.toml --duration 16 --decimate 10 --fault estop@9 --out " +
         out.string());
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("× real time"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("fault e-stop"), std::string::npos) << r.out;
  const std::string c = slurp(out / "telemetry.csv");
  EXPECT_EQ(count_lines(c), 1u + 1600u);
  const std::string header = c.substr(0, c.find('\n'));
  for (const char* col : {"t_s",
                          "x_m",
                          "y_m",
                          "z_m",
                          "roll_rad",
                          "pitch_rad",
                          "yaw_rad",
                          "vx_mps",
                          "vy_mps",
                          "vz_mps",
                          "roll_rate_radps",
                          "pitch_rate_radps",
                          "yaw_rate_radps",
                          "ax_mps2",
                          "ay_mps2",
                          "az_mps2",
                          "speed_mps",
                          "steer_wheel_rad",
                          "throttle",
                          "brake",
                          "gear",
                          "engine_rpm",
                          "fault",
                          "plat_x_m",
                          "plat_y_m",
                          "plat_z_m",
                          "plat_roll_rad",
                          "plat_pitch_rad",
                          "plat_yaw_rad",
                          "plat_fx_mps2",
                          "plat_fy_mps2",
                          "plat_fz_mps2",
                          "len_cmd_1_m",
                          "len_cmd_6_m",
                          "len_meas_1_m",
                          "len_meas_6_m",
                          "valve_1",
                          "valve_6",
                          "homing"}) {
    // (Appended: GCC 12 warns falsely, -Wrestrict, on literal + temporary string.)
    const std::string padded = std::string(",").append(header).append(",");
    EXPECT_NE(padded.find(std::string(",").append(col).append(",")), std::string::npos) << col;
  }
  const std::string js = slurp(out / "run.json");
  EXPECT_NE(js.find("\"final_motion_state\": \"PARKED\""), std::string::npos) << js;
  EXPECT_NE(js.find("\"fault_injected\": \"estop@9\""), std::string::npos) << js;
}

// A full disk while drivesim offline writes: a clear error naming the file and exit status 1
// (not an abort), on a 256 KiB tmpfs the test mounts (root only; skipped elsewhere).
TEST_F(CoreProcess, OfflineOnAFullDiskSaysSoAndExitsOne) {
  const fs::path mnt = dir_ / "small";
  fs::create_directories(mnt);
  if (sh("mount -t tmpfs -o size=256k tmpfs " + mnt.string()).status != 0) {
    GTEST_SKIP() << "cannot mount a tmpfs here (not root?)";
  }
  const Result r =
      sh(kBin + "/drivesim offline -q --config " + kRig + " --scenario " + kSrc +
         "/config/scenarios/iso3888-1-double-lane-change.toml --out " + (mnt / "o").string());
  sh("umount " + mnt.string());
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("telemetry.csv: write failed: No space left on device"), std::string::npos)
      << r.out;
  EXPECT_EQ(r.out.find("terminate"), std::string::npos) << r.out;
}

TEST_F(CoreProcess, LiveCoreWithVirtualDriverAndRecorder) {
  const fs::path hist = dir_ / "latency.hist", csv = dir_ / "telemetry.csv";
  const std::string core = kBin + "/drivesim-core --config " + kRig + " --instance " + instance_ +
                           " --duration 4 --histogram-out " + hist.string() + " > " +
                           (dir_ / "core.log").string() + " 2>&1 &";
  const std::string drv = kBin + "/drivesim-driver -q --instance " + instance_ + " " + kSrc +
                          "/config/scenarios/demo.toml > " + (dir_ / "driver.log").string() +
                          " 2>&1 &";
  const std::string rec =
      kBin + "/drivesim record -q --instance " + instance_ + " --csv " + csv.string();
  const Result r = sh("sh -c '" + core + " " + drv + " " + rec + "; wait'");
  ASSERT_EQ(r.status, 0) << r.out << slurp(dir_ / "core.log") << slurp(dir_ / "driver.log");

  // The recorder saw every tick the core ran (or counted what it lost), with real inputs.
  const std::string c = slurp(csv);
  const std::size_t rows = count_lines(c) - 1;
  EXPECT_GT(rows, 1000u) << slurp(dir_ / "core.log");
  std::istringstream in(c);
  std::string line;
  std::getline(in, line);
  ASSERT_EQ(line.rfind("t_s,x_m,y_m,z_m,", 0), 0u);
  std::vector<std::string> names;
  {
    std::stringstream hs(line);
    for (std::string cell; std::getline(hs, cell, ',');) names.push_back(cell);
  }
  const auto index = [&](const std::string& n) {
    const auto it = std::find(names.begin(), names.end(), n);
    EXPECT_NE(it, names.end()) << n;
    return static_cast<std::size_t>(it - names.begin());
  };
  const std::size_t gap_col = index("gap_before"), seq_col = index("input_seq"),
                    valve_col = index("valve_1");
  std::uint64_t with_input = 0, lost = 0, valve_moving = 0;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ls(line);
    for (std::string cell; std::getline(ls, cell, ',');) f.push_back(cell);
    ASSERT_EQ(f.size(), names.size()) << line;
    lost += std::stoull(f[gap_col]);
    if (std::stoull(f[seq_col]) > 0) ++with_input;
    if (std::stod(f[valve_col]) != 0.0) ++valve_moving;
  }
  // The motion chain ran: the platform homes from its end stops at power-up.
  EXPECT_GT(valve_moving, rows / 2);
  EXPECT_GT(with_input, rows / 2);

  // The saved histogram parses back and accounts for every tick.
  std::ifstream hf(hist);
  ASSERT_TRUE(hf) << slurp(dir_ / "core.log");
  const auto snap = drivesim::latency::parse_cyclictest(hf, hist.string());
  ASSERT_EQ(snap.series.size(), 2u);
  EXPECT_EQ(snap.series[0].count, snap.ticks);
  EXPECT_EQ(snap.series[1].count, snap.ticks);
  EXPECT_GE(snap.ticks, rows);
  EXPECT_EQ(snap.ticks, rows + lost) << "recorder rows + counted gaps must cover every tick";
  // The segment is gone after a clean stop.
  EXPECT_FALSE(fs::exists("/dev/shm/drivesim." + instance_ + ".core"));
}

TEST_F(CoreProcess, SecondCoreOnTheSameInstanceIsRefused) {
  const Result r =
      sh("sh -c '" + kBin + "/drivesim-core -q --config " + kRig + " --instance " + instance_ +
         " --duration 3 & " + wait_for_segment(instance_) + kBin + "/drivesim-core --config " +
         kRig + " --instance " + instance_ + " --duration 1; echo second=$?; wait'");
  EXPECT_NE(r.out.find("second=1"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("in use"), std::string::npos) << r.out;
}

TEST_F(CoreProcess, StaleSegmentOfAKilledCoreIsReplaced) {
  const Result r = sh("sh -c '" + kBin + "/drivesim-core -q --config " + kRig + " --instance " +
                      instance_ + " & p=$!; " + wait_for_segment(instance_) +
                      "sleep 0.2; kill -9 $p; wait $p; ls /dev/shm/drivesim." + instance_ +
                      ".core && " + kBin + "/drivesim-core -q --config " + kRig + " --instance " +
                      instance_ + " --duration 0.5; echo again=$?'");
  EXPECT_NE(r.out.find("again=0"), std::string::npos) << r.out;
}

TEST_F(CoreProcess, RequireRtRefusesWithoutPrivilegeAndDegradesOtherwise) {
  if (::geteuid() != 0 || sh("sh -c 'command -v setpriv'").status != 0) {
    GTEST_SKIP() << "needs root and setpriv to run the core unprivileged";
  }
  const std::string as_nobody =
      "setpriv --reuid=65534 --regid=65534 --clear-groups --inh-caps=-all ";
  const Result refused = sh(as_nobody + kBin + "/drivesim-core --config " + kRig + " --instance " +
                            instance_ + " --duration 0.5 --require-rt");
  EXPECT_EQ(refused.status, 3) << refused.out;
  EXPECT_NE(refused.out.find("FAIL SCHED_FIFO"), std::string::npos) << refused.out;
  EXPECT_NE(refused.out.find("refusing to start"), std::string::npos) << refused.out;
  const Result degraded = sh(as_nobody + kBin + "/drivesim-core --config " + kRig + " --instance " +
                             instance_ + "d --duration 0.5");
  EXPECT_EQ(degraded.status, 0) << degraded.out;
  EXPECT_NE(degraded.out.find("degraded"), std::string::npos) << degraded.out;
  fs::remove("/dev/shm/drivesim." + instance_ + "d.core");
}

}  // namespace

// The console's operator mailbox, written here as drivesim-console writes it: a live core acts on
// an e-stop and a resume given while it runs, and ignores the one left from before it started.
TEST_F(CoreProcess, LiveCoreFollowsTheOperatorMailbox) {
  using namespace drivesim;
  const std::string op_name = shm::operator_segment_name(instance_);
  shm::Segment op = shm::Segment::create(op_name, shm::kOperatorMagic, shm::kOperatorLayoutVersion,
                                         sizeof(shm::OperatorSegment));
  auto& mailbox = op.as<shm::OperatorSegment>();
  mailbox.command.init();
  op.mark_ready();
  std::uint64_t seq = 0;
  auto send = [&](shm::OperatorCommandKind k) {
    shm::OperatorCommand c{};
    c.seq = ++seq;
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    c.time_ns = static_cast<std::int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
    c.kind = k;
    c.source = shm::OperatorSource::kTool;
    c.source_pid = static_cast<std::int32_t>(::getpid());
    mailbox.command.store(c);
  };
  send(shm::OperatorCommandKind::kEstop);  // a previous run's last command
  ::usleep(20000);

  const fs::path log = dir_ / "core.log";
  const pid_t core = fork();
  ASSERT_GE(core, 0);
  if (core == 0) {
    const std::string cmd = "exec " + kBin + "/drivesim-core --config " + kRig + " --instance " +
                            instance_ + " --duration 20 > " + log.string() + " 2>&1";
    execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  auto estop_now = [&](const shm::Segment& seg) {
    shm::VehicleState vs{};
    seg.as<shm::CoreSegment>().vehicle_state.load(vs);
    return (vs.status & shm::kStateEstop) != 0;
  };
  auto wait_until = [&](const shm::Segment& seg, bool want) {
    for (int i = 0; i < 400; ++i) {  // 4 s
      if (estop_now(seg) == want) return true;
      ::usleep(10000);
    }
    return false;
  };
  {
    shm::Segment seg = nonrt::attach_core(instance_, 10.0, false);
    auto& cs = seg.as<shm::CoreSegment>();
    for (int i = 0; i < 500 && cs.status.ticks.load() < 300; ++i) ::usleep(10000);
    ASSERT_GE(cs.status.ticks.load(), 300u) << slurp(log);
    EXPECT_FALSE(estop_now(seg)) << "the command from before the core started was acted on";
    send(shm::OperatorCommandKind::kEstop);
    EXPECT_TRUE(wait_until(seg, true)) << "e-stop not latched\n" << slurp(log);
    send(shm::OperatorCommandKind::kResume);
    EXPECT_TRUE(wait_until(seg, false)) << "e-stop not released by resume\n" << slurp(log);
  }
  ::kill(core, SIGTERM);
  int st = 0;
  ::waitpid(core, &st, 0);
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << slurp(log);
  EXPECT_NE(slurp(log).find("following the operator's mailbox"), std::string::npos) << slurp(log);
  op.mark_closed();
  shm::Segment::unlink(op_name);
}
