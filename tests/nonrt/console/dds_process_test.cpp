// drivesim-console --source dds as a process: its WebSocket shows a live drivesim-core that it
// knows only through drivesim-bridge's topics (the console is given another instance name, so
// the core's segment cannot be what it reads): the core alive with an advancing tick count from
// RigStatus, plots from VehicleState with the platform's pose from MotionState, latency figures
// from LatencyStats, the core's events from ExperimentEvent; then the core stopping. UDP on lo
// (loopback-noshm.xml: no iox-roudi needed). Counts only, no timing.

#include <civetweb.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "console_test_support.hpp"
#include "process.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const std::string kBin = DRIVESIM_BIN_DIR;
const std::string kSrc = DRIVESIM_SOURCE_DIR;

using drivesim::test::Child;
using drivesim::test::sleep_ms;
using drivesim::test::wait_for_port;

struct WsLog {
  std::mutex m;
  std::vector<json> msgs;
};

int on_ws(mg_connection*, int bits, char* data, size_t len, void* user) {
  if ((bits & 0xf) != MG_WEBSOCKET_OPCODE_TEXT) return 1;
  auto* log = static_cast<WsLog*>(user);
  std::lock_guard lk(log->m);
  log->msgs.push_back(json::parse(std::string(data, len), nullptr, false));
  return 1;
}
void on_ws_close(const mg_connection*, void*) {}

// What the WebSocket showed so far.
struct Seen {
  std::size_t hello = 0, statuses = 0, plots = 0, poses = 0, hists = 0, percentiles = 0;
  std::size_t alive = 0, stopped = 0, bridge_alive = 0, core_events = 0, stop_events = 0;
  std::uint64_t first = 0, last = 0;
  std::string source;
};
Seen tally(WsLog& log) {
  Seen s;
  std::lock_guard lk(log.m);
  for (const auto& m : log.msgs) {
    const std::string type = m.value("type", "");
    if (type == "hello") {
      ++s.hello;
      for (const auto& e : m.value("events", json::array())) {
        const std::string t = e.value("text", "");
        s.core_events += t.rfind("core (DDS): ", 0) == 0;
      }
    }
    if (type == "event") {
      const std::string t = m.value("text", "");
      s.core_events += t.rfind("core (DDS): ", 0) == 0;
      s.stop_events += t.find("[core-stopped") != std::string::npos;
    }
    if (type == "plot") {
      ++s.plots;
      s.poses += m.contains("platform_pose") && m["platform_pose"].size() == 6;
    }
    if (type == "histograms") {
      ++s.hists;
      for (const auto& h : m["histograms"])
        s.percentiles +=
            h["name"] == "wake_latency" && h.contains("p99_us") && h["count"].get<double>() > 0;
    }
    if (type != "status") continue;
    ++s.statuses;
    s.source = m.value("source", "");
    for (const auto& p : m["processes"]) {
      if (p["name"] == "drivesim-core" && p["state"] == "alive") {
        const auto hb = p["heartbeat"].get<std::uint64_t>();
        if (s.alive++ == 0) s.first = hb;
        s.last = hb;
      }
      s.stopped += p["name"] == "drivesim-core" && p["state"] == "stopped";
      s.bridge_alive += p["name"] == "drivesim-bridge (DDS)" && p["state"] == "alive";
    }
  }
  return s;
}

TEST(ConsoleDdsProcess, WebSocketShowsTheCoreAliveThroughTheBridgesTopics) {
  mg_init_library(0);
  char tmpl[] = "/tmp/drivesim-console-dds-XXXXXX";
  const fs::path dir = mkdtemp(tmpl);
  const std::string instance = "cdds" + std::to_string(::getpid());
  const std::string domain = std::to_string(100 + ::getpid() % 120);
  const std::string cfg = kSrc + "/config/dds/loopback-noshm.xml";
  Seen s;
  std::string logs;
  {
    std::vector<std::unique_ptr<Child>> kids;
    auto spawn = [&](const std::vector<std::string>& argv, const std::string& log) -> Child& {
      kids.push_back(std::make_unique<Child>(argv, dir / log));
      return *kids.back();
    };
    Child& con = spawn({kBin + "/drivesim-console", "--listen", "127.0.0.1:0", "--instance",
                        instance + "x", "--runs", (dir / "runs").string(), "--source", "dds",
                        "--dds-config", cfg, "--dds-domain", domain},
                       "console.log");
    const int port = wait_for_port(con);
    ASSERT_GT(port, 0) << drivesim::test::slurp(con.log);
    // Five readers: RigStatus, VehicleState, MotionState, LatencyStats, ExperimentEvent.
    Child& bridge = spawn({kBin + "/drivesim-bridge", "--instance", instance, "--dds-config", cfg,
                           "--dds-domain", domain, "--wait", "30", "--wait-subscribers", "5"},
                          "bridge.log");
    WsLog log;
    char err[256] = "";
    mg_connection* ws = mg_connect_websocket_client("127.0.0.1", port, 0, err, sizeof err, "/ws",
                                                    nullptr, on_ws, on_ws_close, &log);
    ASSERT_NE(ws, nullptr) << err;
    for (int i = 0; i < 300; ++i) {
      if (drivesim::test::slurp(bridge.log).find("subscribers matched") != std::string::npos) break;
      sleep_ms(50);
    }
    Child& core = spawn({kBin + "/drivesim-core", "-q", "--config", kSrc + "/config/rig.toml",
                         "--instance", instance, "--duration", "30"},
                        "core.log");
    // Until the core shows alive with an advancing tick count, plots with the pose, latency
    // percentiles and the core's first event (bounded at 20 s).
    for (int i = 0; i < 200; ++i) {
      sleep_ms(100);
      s = tally(log);
      if (s.alive >= 2 && s.last > s.first && s.poses > 0 && s.percentiles > 0 && s.core_events > 0)
        break;
    }
    const int core_rc = core.stop();
    // Until the status says the core stopped (the bridge's RigStatus), bounded at 10 s.
    for (int i = 0; i < 100 && (s.stopped == 0 || s.stop_events == 0); ++i) {
      sleep_ms(100);
      s = tally(log);
    }
    mg_close_connection(ws);
    EXPECT_EQ(core_rc, 0);
    EXPECT_EQ(bridge.stop(), 0);
    EXPECT_EQ(con.stop(), 0);
    for (const char* f : {"console.log", "bridge.log", "core.log"})
      logs += std::string("--- ") + f + ":\n" + drivesim::test::slurp(dir / f) + "\n";
  }
  std::printf(
      "websocket: %zu status (%zu core alive, %zu stopped), %zu plot (%zu with the pose), %zu "
      "histograms (%zu with percentiles), %zu core events; core ticks %llu -> %llu\n",
      s.statuses, s.alive, s.stopped, s.plots, s.poses, s.hists, s.percentiles, s.core_events,
      static_cast<unsigned long long>(s.first), static_cast<unsigned long long>(s.last));
  EXPECT_EQ(s.hello, 1u);
  EXPECT_EQ(s.source, "dds") << logs;
  EXPECT_GE(s.alive, 2u) << logs;
  EXPECT_GT(s.last, s.first) << logs;
  EXPECT_GT(s.bridge_alive, 0u) << logs;
  EXPECT_GT(s.poses, 0u) << logs;
  EXPECT_GT(s.percentiles, 0u) << logs;
  EXPECT_GT(s.core_events, 0u) << logs;
  EXPECT_GT(s.stopped, 0u) << logs;
  EXPECT_GT(s.stop_events, 0u) << logs;
  fs::remove("/dev/shm/drivesim." + instance + ".core");
  for (const char* x : {".core", ".operator"})
    fs::remove("/dev/shm/drivesim." + instance + "x" + x);
  fs::remove_all(dir);
}

TEST(ConsoleDdsProcess, SourceOptionsAreCheckedByName) {
  auto r = drivesim::test::sh(kBin + "/drivesim-console --source tcp");
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_NE(r.out.find("--source: 'tcp' is not shm or dds"), std::string::npos) << r.out;
  r = drivesim::test::sh(kBin + "/drivesim-console --dds-domain 3");
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_NE(r.out.find("--dds-config and --dds-domain are for --source dds"), std::string::npos)
      << r.out;
}

}  // namespace
