// drivesim-console as a process: beside a live drivesim-core (non-RT, as the integration test
// starts it) its WebSocket status shows the core alive with an advancing heartbeat; the token
// rule at start and on the controls; a run started and stopped over REST, with its run folder,
// and the e-stop reaching the core through the driver-input path. Counts only, no timing.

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

#include "drivesim/nonrt/core_attach.hpp"
#include "drivesim/shm/operator.hpp"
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

struct Http {
  int status = 0;
  std::string body;
};

// The request always goes to 127.0.0.1:port; `host` is what its Host header says.
Http request(int port, const std::string& method, const std::string& path,
             const std::string& body = "", const std::string& extra_headers = "",
             const std::string& host = "127.0.0.1") {
  char err[256] = "";
  mg_connection* c = mg_download("127.0.0.1", port, 0, err, sizeof err,
                                 "%s %s HTTP/1.0\r\nHost: %s:%d\r\nContent-Length: %zu\r\n%s\r\n%s",
                                 method.c_str(), path.c_str(), host.c_str(), port, body.size(),
                                 extra_headers.c_str(), body.c_str());
  Http r;
  if (!c) {
    r.body = err;
    return r;
  }
  r.status = mg_get_response_info(c)->status_code;
  char buf[4096];
  int n;
  while ((n = mg_read(c, buf, sizeof buf)) > 0) r.body.append(buf, static_cast<std::size_t>(n));
  mg_close_connection(c);
  return r;
}

class ConsoleProcess : public ::testing::Test {
 protected:
  void SetUp() override {
    mg_init_library(0);
    char tmpl[] = "/tmp/drivesim-console-XXXXXX";
    dir_ = mkdtemp(tmpl);
    instance_ = "con" + std::to_string(::getpid());
  }
  void TearDown() override {
    children_.clear();
    for (const char* s : {".core", ".operator"}) fs::remove("/dev/shm/drivesim." + instance_ + s);
    fs::remove_all(dir_);
  }
  Child& spawn(const std::vector<std::string>& argv, const std::string& log) {
    children_.push_back(std::make_unique<Child>(argv, dir_ / log));
    return *children_.back();
  }
  Child& console(std::vector<std::string> extra = {}) {
    std::vector<std::string> a{
        kBin + "/drivesim-console", "--listen", "127.0.0.1:0", "--instance", instance_, "--runs",
        (dir_ / "runs").string()};
    a.insert(a.end(), extra.begin(), extra.end());
    return spawn(a, "console.log");
  }
  fs::path dir_;
  std::string instance_;
  std::vector<std::unique_ptr<Child>> children_;
};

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

TEST_F(ConsoleProcess, WebSocketStatusShowsALiveCoreWithAnAdvancingHeartbeat) {
  Child& core = spawn({kBin + "/drivesim-core", "-q", "--config", kSrc + "/config/rig.toml",
                       "--instance", instance_, "--duration", "30"},
                      "core.log");
  Child& con = console();
  const int port = wait_for_port(con);
  ASSERT_GT(port, 0) << drivesim::test::slurp(con.log);
  WsLog log;
  char err[256] = "";
  mg_connection* ws = mg_connect_websocket_client("127.0.0.1", port, 0, err, sizeof err, "/ws",
                                                  nullptr, on_ws, on_ws_close, &log);
  ASSERT_NE(ws, nullptr) << err;
  // Until two status messages show the core alive with different heartbeats (bounded at 15 s).
  std::uint64_t first = 0, last = 0;
  std::size_t alive = 0, statuses = 0, plots = 0, hists = 0, hello = 0;
  double hist_count = 0;
  for (int i = 0; i < 150 && !(alive >= 2 && last > first && hists > 0); ++i) {
    sleep_ms(100);
    std::lock_guard lk(log.m);
    alive = statuses = plots = hists = hello = 0;
    for (const auto& m : log.msgs) {
      const std::string type = m.value("type", "");
      hello += type == "hello";
      plots += type == "plot";
      if (type == "histograms") {
        ++hists;
        for (const auto& h : m["histograms"])
          if (h["name"] == "wake_latency") hist_count = h["count"].get<double>();
      }
      if (type != "status") continue;
      ++statuses;
      for (const auto& p : m["processes"]) {
        if (p["name"] == "drivesim-core" && p["state"] == "alive") {
          const auto hb = p["heartbeat"].get<std::uint64_t>();
          if (alive++ == 0) first = hb;
          last = hb;
        }
      }
    }
  }
  mg_close_connection(ws);
  std::printf(
      "websocket: %zu hello, %zu status, %zu plot, %zu histogram messages; core heartbeat %llu -> "
      "%llu;"
      " wake-latency samples %.0f\n",
      hello, statuses, plots, hists, static_cast<unsigned long long>(first),
      static_cast<unsigned long long>(last), hist_count);
  EXPECT_EQ(hello, 1u);
  EXPECT_GE(alive, 2u) << drivesim::test::slurp(core.log);
  EXPECT_GT(last, first);
  EXPECT_GT(plots, 0u);
  EXPECT_GT(hist_count, 0);
  // The core is not the console's: stopping it shows as stopped, not as a fault of the console.
  EXPECT_EQ(core.stop(), 0);
  EXPECT_EQ(con.stop(), 0) << drivesim::test::slurp(con.log);
}

TEST_F(ConsoleProcess, RefusesToListenBeyondLoopbackWithoutAToken) {
  // Refused before anything is bound: no traffic leaves loopback.
  const auto r =
      drivesim::test::sh(kBin + "/drivesim-console --listen 0.0.0.0:0 --instance " + instance_, 20);
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_NE(
      r.out.find(
          "is beyond loopback: a token is required there (--token FILE|VALUE); refusing to start"),
      std::string::npos)
      << r.out;
  const auto bad =
      drivesim::test::sh(kBin + "/drivesim-console --listen 127.0.0.1 --instance " + instance_, 20);
  EXPECT_EQ(bad.status, 2) << bad.out;
  EXPECT_NE(bad.out.find("expected ADDR:PORT"), std::string::npos) << bad.out;
  EXPECT_EQ(drivesim::test::sh(kBin + "/drivesim-console --help").status, 0);
}

TEST_F(ConsoleProcess, ATokenGuardsTheControlsButNotTheStatus) {
  Child& con = console({"--token", "lab-token-0123456789"});
  const int port = wait_for_port(con);
  ASSERT_GT(port, 0) << drivesim::test::slurp(con.log);
  const Http info = request(port, "GET", "/api/info");
  EXPECT_EQ(info.status, 200);
  EXPECT_EQ(json::parse(info.body)["token_required"], true);
  const Http none = request(port, "POST", "/api/command", R"({"cmd":"estop"})");
  EXPECT_EQ(none.status, 403) << none.body;
  EXPECT_NE(none.body.find("this console needs its token"), std::string::npos) << none.body;
  const Http wrong = request(port, "POST", "/api/command", R"({"cmd":"estop","token":"nope"})");
  EXPECT_EQ(wrong.status, 403);
  EXPECT_NE(wrong.body.find("wrong token"), std::string::npos) << wrong.body;
  // The right token (in the body or as a bearer header) passes; then the command's own rule.
  const Http right =
      request(port, "POST", "/api/command", R"({"cmd":"stop","token":"lab-token-0123456789"})");
  EXPECT_EQ(right.status, 400);
  EXPECT_NE(right.body.find("no run is going"), std::string::npos) << right.body;
  const Http bearer = request(port, "POST", "/api/command", R"({"cmd":"stop"})",
                              "Authorization: Bearer lab-token-0123456789\r\n");
  EXPECT_NE(bearer.body.find("no run is going"), std::string::npos) << bearer.body;
  // Another origin's page is refused (the browser sends Origin).
  const Http cross =
      request(port, "POST", "/api/command", R"({"cmd":"stop"})", "Origin: http://evil.example\r\n");
  EXPECT_EQ(cross.status, 403);
  // A page of a name re-pointed at 127.0.0.1 (DNS rebinding) sends its own name as Host.
  const Http rebound =
      request(port, "POST", "/api/command", R"({"cmd":"stop"})",
              "Origin: http://evil.example:" + std::to_string(port) + "\r\n", "evil.example");
  EXPECT_EQ(rebound.status, 403) << rebound.body;
  EXPECT_EQ(request(port, "GET", "/api/info", "", "", "evil.example").status, 403);
  EXPECT_EQ(request(port, "GET", "/api/info", "", "", "localhost").status, 200);
  const Http bad =
      request(port, "POST", "/api/command", R"({"cmd":"start","token":"lab-token-0123456789"})");
  EXPECT_EQ(bad.status, 400);
  EXPECT_NE(bad.body.find("field 'scenario': required to start a run"), std::string::npos)
      << bad.body;
  EXPECT_EQ(request(port, "GET", "/api/nothing").status, 404);
}

class ConsoleRun : public ConsoleProcess, public ::testing::WithParamInterface<const char*> {};

TEST_P(ConsoleRun, StartsWritesItsFolderTakesTheEstopAndStops) {
  const std::string set = GetParam();
  if (set == "full") {
    for (const char* p : {"drivesim-rig-sim", "drivesim-daq", "drivesim-cab-emu", "drivesim-cab"})
      if (access((kBin + "/" + p).c_str(), X_OK) != 0) GTEST_SKIP() << p << " is not built";
  }
  Child& con = console({"--rig-set", set});
  const int port = wait_for_port(con);
  ASSERT_GT(port, 0) << drivesim::test::slurp(con.log);
  const Http sc = request(port, "GET", "/api/scenarios");
  ASSERT_EQ(sc.status, 200);
  EXPECT_NE(sc.body.find("pull away, lane change, brake to stop"), std::string::npos);
  const Http missing = request(port, "POST", "/api/command",
                               R"({"cmd":"start","scenario":"nosuch.toml","participant":"P01"})");
  EXPECT_EQ(missing.status, 400);
  EXPECT_NE(missing.body.find("field 'scenario': no 'nosuch.toml' in"), std::string::npos)
      << missing.body;
  const Http start = request(
      port, "POST", "/api/command",
      R"({"cmd":"start","scenario":"demo.toml","participant":"P01","notes":"process test"})");
  ASSERT_EQ(start.status, 200) << start.body;
  const std::string id = json::parse(start.body)["run"];
  const fs::path run = dir_ / "runs" / id;
  EXPECT_EQ(request(port, "POST", "/api/command",
                    R"({"cmd":"start","scenario":"demo.toml","participant":"P02"})")
                .status,
            400);  // one run at a time

  // The e-stop reaches the core through the operator mailbox: its state shows it latched.
  drivesim::shm::Segment seg = drivesim::nonrt::attach_core(instance_, 10, false);
  auto& cs = seg.as<drivesim::shm::CoreSegment>();
  for (int i = 0; i < 100 && cs.status.inputs_received.load() == 0; ++i) sleep_ms(50);
  EXPECT_GT(cs.status.inputs_received.load(), 0u);
  const Http estop = request(port, "POST", "/api/command", R"({"cmd":"estop"})");
  EXPECT_EQ(estop.status, 200) << estop.body;
  bool latched = false;
  for (int i = 0; i < 100 && !latched; ++i) {
    drivesim::shm::VehicleState vs{};
    latched = cs.vehicle_state.load(vs) == drivesim::shm::ReadStatus::kOk &&
              (vs.status & drivesim::shm::kStateEstop);
    if (!latched) sleep_ms(50);
  }
  EXPECT_TRUE(latched);
  // The run's own input producer keeps the driver-input ring: the console does not take it.
  EXPECT_NE(cs.driver_input.producer_pid(), con.pid);
  // The operator mailbox has it too, for the core and the DAQ to read.
  auto op = drivesim::shm::Segment::open(
      drivesim::shm::operator_segment_name(instance_), drivesim::shm::kOperatorMagic,
      drivesim::shm::kOperatorLayoutVersion, sizeof(drivesim::shm::OperatorSegment),
      drivesim::shm::Segment::Access::kReadOnly);
  drivesim::shm::OperatorMailboxReader reader;
  drivesim::shm::OperatorCommand oc{};
  ASSERT_TRUE(reader.poll(op.as<drivesim::shm::OperatorSegment>(), oc));
  EXPECT_EQ(oc.kind, drivesim::shm::OperatorCommandKind::kEstop);

  const Http stop = request(port, "POST", "/api/command", R"({"cmd":"stop"})");
  EXPECT_EQ(stop.status, 200) << stop.body;
  const json rj = json::parse(drivesim::test::slurp(run / "run.json"), nullptr, false);
  ASSERT_TRUE(rj.is_object()) << run;
  EXPECT_EQ(rj["participant"], "P01");
  EXPECT_EQ(rj["notes"], "process test");
  EXPECT_EQ(rj["scenario"]["file"], "demo.toml");
  EXPECT_EQ(rj["scenario"]["name"], "pull away, lane change, brake to stop");
  EXPECT_EQ(rj["software"]["version"].get<std::string>().rfind("0.", 0), 0u);
  EXPECT_EQ(rj["state"], "stopped");
  EXPECT_EQ(rj["rig_set"], set);
  EXPECT_EQ(rj["processes"].size(), set == "full" ? 6u : 3u);
  EXPECT_EQ(rj["exit"]["drivesim-core"], 0) << drivesim::test::slurp(run / "drivesim-core.log");
  EXPECT_EQ(rj["events"][0]["operator"], "estop");
  const std::string csv = drivesim::test::slurp(run / "telemetry.csv");
  std::size_t rows = 0;
  for (char ch : csv) rows += ch == '\n';
  std::printf("run %s: %zu telemetry rows, latency.hist %s\n", id.c_str(), rows,
              fs::exists(run / "latency.hist") ? "written" : "missing");
  EXPECT_GT(rows, 1u);
  EXPECT_TRUE(fs::exists(run / "latency.hist"));
  EXPECT_EQ(con.stop(), 0) << drivesim::test::slurp(con.log);
  EXPECT_FALSE(fs::exists("/dev/shm/drivesim." + instance_ + ".operator"));  // removed at exit
}

INSTANTIATE_TEST_SUITE_P(RigSets, ConsoleRun, ::testing::Values("simple", "full"));

// With the DAQ link (full set) safe home and resume reach the servo-DAQ bridge, which takes over
// and parks the platform; the console shows the DAQ's segment and its feedback alive.
TEST_F(ConsoleProcess, SafeHomeAndResumeReachTheServoDaqBridgeInTheFullSet) {
  for (const char* p : {"drivesim-rig-sim", "drivesim-daq", "drivesim-cab-emu", "drivesim-cab"})
    if (access((kBin + "/" + p).c_str(), X_OK) != 0) GTEST_SKIP() << p << " is not built";
  Child& con = console({"--rig-set", "full"});
  const int port = wait_for_port(con);
  ASSERT_GT(port, 0) << drivesim::test::slurp(con.log);
  const Http start = request(port, "POST", "/api/command",
                             R"({"cmd":"start","scenario":"demo.toml","participant":"P03"})");
  ASSERT_EQ(start.status, 200) << start.body;
  // Until the status shows the DAQ's segment and its feedback alive (bounded at 15 s).
  bool daq = false, feedback = false;
  for (int i = 0; i < 150 && !(daq && feedback); ++i) {
    sleep_ms(100);
    const json st = json::parse(request(port, "GET", "/api/status").body, nullptr, false);
    if (!st.is_object() || !st.contains("processes")) continue;
    for (const auto& p : st["processes"]) {
      const std::string n = p["name"];
      if (n.find("/drivesim." + instance_ + ".daq") != std::string::npos && p["state"] == "alive")
        daq = true;
      if (n == "servo-DAQ feedback" && p["state"] == "alive") feedback = true;
    }
  }
  EXPECT_TRUE(daq);
  EXPECT_TRUE(feedback);
  const Http home = request(port, "POST", "/api/command", R"({"cmd":"safe_home"})");
  EXPECT_EQ(home.status, 200) << home.body;
  EXPECT_NE(home.body.find("servo-DAQ bridge: safe-home taken"), std::string::npos) << home.body;
  const Http resume = request(port, "POST", "/api/command", R"({"cmd":"resume"})");
  EXPECT_EQ(resume.status, 200) << resume.body;
  EXPECT_NE(resume.body.find("servo-DAQ bridge: resume taken"), std::string::npos) << resume.body;
  EXPECT_EQ(request(port, "POST", "/api/command", R"({"cmd":"stop"})").status, 200);
  EXPECT_EQ(con.stop(), 0) << drivesim::test::slurp(con.log);
}

// A run ends by itself with its core (a scenario shortened to 2 s): finished, all exits 0.
TEST_F(ConsoleProcess, ARunFinishesWithItsCore) {
  fs::create_directories(dir_ / "scenarios");
  std::string demo = drivesim::test::slurp(kSrc + "/config/scenarios/demo.toml");
  const auto at = demo.find("duration_s = 20.0");
  ASSERT_NE(at, std::string::npos);
  demo.replace(at, 17, "duration_s = 2.0");
  std::ofstream(dir_ / "scenarios" / "short.toml") << demo;
  Child& con = console({"--rig-set", "simple", "--scenarios", (dir_ / "scenarios").string()});
  const int port = wait_for_port(con);
  ASSERT_GT(port, 0) << drivesim::test::slurp(con.log);
  const Http start = request(port, "POST", "/api/command",
                             R"({"cmd":"start","scenario":"short.toml","participant":"P04"})");
  ASSERT_EQ(start.status, 200) << start.body;
  const fs::path run = dir_ / "runs" / json::parse(start.body)["run"].get<std::string>();
  json rj;
  for (int i = 0; i < 300; ++i) {  // bounded at 30 s; the core runs 2 + 1.5 s
    sleep_ms(100);
    rj = json::parse(drivesim::test::slurp(run / "run.json"), nullptr, false);
    if (rj.is_object() && rj["state"] != "running") break;
  }
  EXPECT_EQ(rj["state"], "finished") << rj.dump(2);
  for (const auto& [name, code] : rj["exit"].items()) EXPECT_EQ(code, 0) << name;
  EXPECT_TRUE(rj.contains("ended_utc"));
  const std::string events = request(port, "GET", "/api/events").body;
  EXPECT_NE(events.find("finished (its processes ended)"), std::string::npos) << events;
  EXPECT_EQ(con.stop(), 0);
}

}  // namespace
