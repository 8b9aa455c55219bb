// The console's rules without a server: command validation (each error names the field and the
// rule), the token rule, the listen address, the JSON it sends, the scenario list, and the
// operator mailbox between its writer and an rt-side reader.

#include "drivesim/console/protocol.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "drivesim/console/operator_mailbox.hpp"
#include "drivesim/console/run_controller.hpp"
#include "drivesim/console/scenarios.hpp"

namespace {

using namespace drivesim::console;
namespace fs = std::filesystem;

// The message of the std::invalid_argument that `f` throws ("" when it does not throw).
template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

std::string cmd_error(const std::string& text) {
  return error_of([&] { parse_command(text); });
}

TEST(ConsoleCommand, StartCarriesScenarioParticipantNotesTokenAndId) {
  const Command c = parse_command(
      R"({"cmd":"start","scenario":"demo.toml","participant":"P07","notes":"line 1\nline 2","token":"t","id":5})");
  EXPECT_EQ(c.kind, CommandKind::kStart);
  EXPECT_EQ(c.scenario, "demo.toml");
  EXPECT_EQ(c.participant, "P07");
  EXPECT_EQ(c.notes, "line 1\nline 2");
  EXPECT_EQ(c.token, "t");
  EXPECT_EQ(c.id, 5);
  EXPECT_EQ(parse_command(R"({"cmd":"safe_home"})").kind, CommandKind::kSafeHome);
  EXPECT_EQ(parse_command(R"({"cmd":"estop","id":"a"})").id, "a");
  EXPECT_EQ(parse_command(R"({"cmd":"clear"})").kind, CommandKind::kClear);
}

TEST(ConsoleCommand, BadMessagesNameTheFieldAndTheRule) {
  EXPECT_EQ(cmd_error("{nope").rfind("not JSON: ", 0), 0u);
  EXPECT_EQ(cmd_error("[1]"), "a command is a JSON object, e.g. {\"cmd\": \"stop\"}");
  EXPECT_EQ(cmd_error("{}"),
            "field 'cmd': required (start, stop, estop, safe_home, resume, clear)");
  EXPECT_EQ(cmd_error(R"({"cmd":3})"), "field 'cmd': must be a string");
  EXPECT_EQ(cmd_error(R"({"cmd":"launch"})"),
            "field 'cmd': 'launch' is not one of start, stop, estop, safe_home, resume, clear");
  EXPECT_EQ(cmd_error(R"({"cmd":"start","participant":"P1"})"),
            "field 'scenario': required to start a run");
  EXPECT_EQ(cmd_error(R"({"cmd":"start","scenario":"demo.toml"})"),
            "field 'participant': required to start a run");
  EXPECT_EQ(cmd_error(R"({"cmd":"start","scenario":"demo.toml","participant":""})"),
            "field 'participant': required to start a run");
  EXPECT_EQ(
      cmd_error(R"({"cmd":"start","scenario":"../etc/x.toml","participant":"P"})"),
      "field 'scenario': '../etc/x.toml' is not a file name in the scenarios folder (NAME.toml)");
  EXPECT_EQ(cmd_error(R"({"cmd":"start","scenario":"demo.txt","participant":"P"})"),
            "field 'scenario': 'demo.txt' is not a file name in the scenarios folder (NAME.toml)");
  EXPECT_EQ(cmd_error(R"({"cmd":"start","scenario":"de mo.toml","participant":"P"})"),
            "field 'scenario': 'de mo.toml' may only have A-Z a-z 0-9 _ - .");
  EXPECT_EQ(cmd_error(R"({"cmd":"start","scenario":"demo.toml","participant":"P\u0007"})"),
            "field 'participant': has a control character");
  EXPECT_EQ(cmd_error(R"({"cmd":"start","scenario":"demo.toml","participant":")" +
                      std::string(65, 'x') + "\"}"),
            "field 'participant': longer than 64 characters");
  // 64 characters of two bytes each are still 64 characters.
  std::string umlauts;
  for (int i = 0; i < 64; ++i) umlauts += "\xc3\xa4";
  EXPECT_EQ(
      parse_command(R"({"cmd":"start","scenario":"demo.toml","participant":")" + umlauts + "\"}")
          .participant,
      umlauts);
  EXPECT_EQ(cmd_error(R"({"cmd":"start","scenario":"demo.toml","participant":"P","notes":")" +
                      std::string(4001, 'n') + "\"}"),
            "field 'notes': longer than 4000 characters");
  EXPECT_EQ(cmd_error(R"({"cmd":"start","scenario":"demo.toml","participant":"P","notes":5})"),
            "field 'notes': must be a string");
  EXPECT_EQ(cmd_error(R"({"cmd":"stop","scenario":"demo.toml"})"),
            "field 'scenario': not a field of 'stop' (only 'start' takes it)");
  EXPECT_EQ(cmd_error(R"({"cmd":"stop","force":true})"), "field 'force': not a field of 'stop'");
  EXPECT_EQ(cmd_error(R"({"cmd":"stop","token":1})"), "field 'token': must be a string");
  EXPECT_EQ(cmd_error(R"({"cmd":"stop","id":[1]})"), "field 'id': must be an integer or a string");
}

TEST(ConsoleListen, AddressesAndLoopback) {
  const ListenAddress a = parse_listen("127.0.0.1:8080");
  EXPECT_EQ(a.host, "127.0.0.1");
  EXPECT_EQ(a.port, 8080);
  EXPECT_TRUE(a.loopback);
  EXPECT_EQ(a.civetweb_ports(), "127.0.0.1:8080");
  EXPECT_TRUE(parse_listen("127.3.4.5:0").loopback);
  EXPECT_TRUE(parse_listen("localhost:1").loopback);
  EXPECT_EQ(parse_listen("localhost:1").civetweb_ports(), "127.0.0.1:1");
  const ListenAddress v6 = parse_listen("[::1]:9000");
  EXPECT_TRUE(v6.loopback);
  EXPECT_EQ(v6.civetweb_ports(), "[::1]:9000");
  EXPECT_FALSE(parse_listen("0.0.0.0:8080").loopback);
  EXPECT_FALSE(parse_listen("192.168.1.20:8080").loopback);
  EXPECT_FALSE(parse_listen("[::]:8080").loopback);
  EXPECT_FALSE(parse_listen("128.0.0.1:80").loopback);
  EXPECT_EQ(error_of([] { parse_listen("8080"); }),
            "--listen '8080': expected ADDR:PORT (e.g. 127.0.0.1:8080)");
  EXPECT_EQ(error_of([] { parse_listen("127.0.0.1:99999"); }),
            "--listen '127.0.0.1:99999': port '99999' is not 0…65535");
  EXPECT_EQ(error_of([] { parse_listen("127.0.0.1:x"); }),
            "--listen '127.0.0.1:x': port 'x' is not 0…65535");
  EXPECT_EQ(error_of([] { parse_listen("console.lab:80"); }),
            "--listen 'console.lab:80': 'console.lab' is not an IP address (or localhost)");
  EXPECT_EQ(error_of([] { parse_listen("::1:80"); }),
            "--listen '::1:80': an IPv6 address goes in brackets: [::1]:8080");
}

TEST(ConsoleToken, RequiredBeyondLoopbackOnly) {
  EXPECT_EQ(
      error_of([] { check_token_rule(parse_listen("0.0.0.0:8080"), std::nullopt); }),
      "--listen 0.0.0.0:8080 is beyond loopback: a token is required there (--token FILE|VALUE); "
      "refusing to start");
  EXPECT_EQ(
      error_of([] { check_token_rule(parse_listen("0.0.0.0:8080"), std::string("abcdefghijkl")); }),
      "");
  EXPECT_EQ(error_of([] { check_token_rule(parse_listen("127.0.0.1:8080"), std::nullopt); }), "");
  // No token: every command passes; with one, only the same string does.
  EXPECT_TRUE(token_ok(std::nullopt, ""));
  const std::optional<std::string> t = "s3cret-token-123";
  EXPECT_TRUE(token_ok(t, "s3cret-token-123"));
  EXPECT_FALSE(token_ok(t, ""));
  EXPECT_FALSE(token_ok(t, "s3cret-token-12"));
  EXPECT_FALSE(token_ok(t, "s3cret-token-1234"));
  EXPECT_FALSE(token_ok(t, "S3cret-token-123"));
}

TEST(ConsoleToken, FromAFileOrAValue) {
  char tmpl[] = "/tmp/drivesim-console-tok-XXXXXX";
  const fs::path dir = mkdtemp(tmpl);
  std::ofstream(dir / "tok") << "abcdefghijklmnop  \nsecond line ignored\n";
  EXPECT_EQ(resolve_token((dir / "tok").string()), "abcdefghijklmnop");
  EXPECT_EQ(resolve_token("value-that-is-long"), "value-that-is-long");
  EXPECT_EQ(error_of([] { resolve_token("short"); }), "--token is shorter than 12 characters");
  EXPECT_EQ(error_of([] { resolve_token("has a space in it"); }),
            "--token has a space or a control character");
  std::ofstream(dir / "short") << "abc\n";
  EXPECT_EQ(error_of([&] { resolve_token((dir / "short").string()); }),
            "--token: the first line of '" + (dir / "short").string() +
                "' is shorter than 12 characters");
  fs::remove_all(dir);
}

TEST(ConsoleJson, SamplesStatusAndHistograms) {
  PlotSample s;
  s.t_s = 1.5;
  s.tick = 1500;
  s.speed_mps = 12.5;
  s.have_struts = true;
  s.strut_setpoint_m[5] = 1.25;
  const auto j = to_json(s);
  EXPECT_EQ(j["tick"], 1500);
  EXPECT_DOUBLE_EQ(j["speed_mps"].get<double>(), 12.5);
  EXPECT_DOUBLE_EQ(j["strut_setpoint_m"][5].get<double>(), 1.25);
  EXPECT_FALSE(j.contains("strut_measured_m"));  // no DAQ link: absent, not zeros
  ProcessStatus p;
  p.name = "drivesim-core";
  p.state = "alive";
  p.heartbeat = 42;
  p.counters = {{"ticks", 42}};
  auto pj = to_json(p);
  EXPECT_TRUE(pj["heartbeat_age_s"].is_null());
  p.heartbeat_age_s = 0.25;
  pj = to_json(p);
  EXPECT_DOUBLE_EQ(pj["heartbeat_age_s"].get<double>(), 0.25);
  EXPECT_EQ(pj["counters"][0][0], "ticks");
  HistogramSnapshot h;
  h.name = "wake_latency";
  h.count = 3;
  h.bins = {{2, 1}, {7, 2}};
  const auto hj = to_json(h);
  EXPECT_EQ(hj["bins"][1][0], 7);
  EXPECT_EQ(hj["bins"][1][1], 2);
}

// What only the DDS source has: the platform's pose, percentiles without bins.
TEST(ConsoleJson, PoseAndPercentilesOnlyWhenTheSourceHasThem) {
  PlotSample s;
  EXPECT_FALSE(to_json(s).contains("platform_pose"));
  s.have_pose = true;
  s.platform_pose[2] = -0.05;
  s.platform_pose[5] = 0.01;
  const auto j = to_json(s);
  ASSERT_EQ(j["platform_pose"].size(), 6u);
  EXPECT_DOUBLE_EQ(j["platform_pose"][2].get<double>(), -0.05);
  EXPECT_DOUBLE_EQ(j["platform_pose"][5].get<double>(), 0.01);
  HistogramSnapshot h;
  h.name = "wake_latency";
  EXPECT_FALSE(to_json(h).contains("p99_us"));
  h.count = 10;
  h.p50_us = 12;
  h.p99_us = 40;
  h.p999_us = 95;
  const auto hj = to_json(h);
  EXPECT_DOUBLE_EQ(hj["p99_us"].get<double>(), 40.0);
  EXPECT_DOUBLE_EQ(hj["p999_us"].get<double>(), 95.0);
  EXPECT_TRUE(hj["bins"].empty());
}

TEST(ConsoleScenarios, NamesFromTheFilesAndBrokenFilesListedWithTheirError) {
  const auto list = list_scenarios(fs::path(DRIVESIM_SOURCE_DIR) / "config/scenarios");
  const ScenarioEntry* demo = find_scenario(list, "demo.toml");
  ASSERT_NE(demo, nullptr);
  EXPECT_EQ(demo->name, "pull away, lane change, brake to stop");
  EXPECT_DOUBLE_EQ(demo->duration_s, 20.0);
  EXPECT_TRUE(demo->error.empty()) << demo->error;
  char tmpl[] = "/tmp/drivesim-console-sc-XXXXXX";
  const fs::path dir = mkdtemp(tmpl);
  std::ofstream(dir / "broken.toml") << "[scenario]\nname = 3\n";
  std::ofstream(dir / "notes.txt") << "not a scenario\n";
  const auto mine = list_scenarios(dir);
  ASSERT_EQ(mine.size(), 1u);
  EXPECT_EQ(mine[0].file, "broken.toml");
  EXPECT_NE(mine[0].error.find("broken.toml"), std::string::npos) << mine[0].error;
  fs::remove_all(dir);
}

TEST(ConsoleRunFiles, TheFullSetsRigAndBusFilesAsScriptsDemoWritesThem) {
  const std::string rig =
      "[rig]\nthreads = \"threads.toml\"\nvehicle = \"vehicles/v.toml\"  # comment\n"
      "scenario = \"/abs/s.toml\"\n[motion]\nplatform = \"platform/p.toml\"\nrig = \"simulated\"\n"
      "feedback_timeout_ms = 5         # DAQ link\nmy_rig = \"simulated\"\n";
  const std::string out = full_rig_text(rig, "/cfg");
  EXPECT_NE(out.find("threads = \"/cfg/threads.toml\""), std::string::npos) << out;
  EXPECT_NE(out.find("vehicle = \"/cfg/vehicles/v.toml\"  # comment"), std::string::npos) << out;
  EXPECT_NE(out.find("scenario = \"/abs/s.toml\""), std::string::npos) << out;  // absolute: kept
  EXPECT_NE(out.find("platform = \"/cfg/platform/p.toml\""), std::string::npos) << out;
  EXPECT_NE(out.find("\nrig = \"daq\"\n"), std::string::npos) << out;
  EXPECT_NE(out.find("feedback_timeout_ms = 20         # DAQ link"), std::string::npos) << out;
  EXPECT_NE(out.find("my_rig = \"simulated\""), std::string::npos) << out;  // only the key itself
  const std::string bus =
      "[daq]\nplatform = \"../platform/seed_6dof.toml\"\n[bus]\n"
      "socket = \"/tmp/drivesim.daq.can\"\npeer = \"/tmp/drivesim.rig-sim.can\"\n";
  const std::string b = bus_file_text(bus, "/cfg", "/runs/r1");
  EXPECT_EQ(b,
            "[daq]\nplatform = \"/cfg/platform/seed_6dof.toml\"\n[bus]\n"
            "socket = \"/runs/r1/daq.can\"\npeer = \"/runs/r1/rig-sim.can\"\n");
}

TEST(OperatorMailbox, EachCommandIsSeenOnceByAReaderInOrder) {
  const std::string instance = "cmb" + std::to_string(::getpid());
  OperatorMailbox box(instance);
  auto seg = drivesim::shm::Segment::open(
      drivesim::shm::operator_segment_name(instance), drivesim::shm::kOperatorMagic,
      drivesim::shm::kOperatorLayoutVersion, sizeof(drivesim::shm::OperatorSegment),
      drivesim::shm::Segment::Access::kReadOnly);
  const auto& os = seg.as<drivesim::shm::OperatorSegment>();
  drivesim::shm::OperatorMailboxReader reader;
  drivesim::shm::OperatorCommand c{};
  EXPECT_FALSE(reader.poll(os, c));  // nothing sent yet
  using K = drivesim::shm::OperatorCommandKind;
  EXPECT_EQ(box.send(K::kEstop, drivesim::shm::OperatorSource::kTool), 1u);
  ASSERT_TRUE(reader.poll(os, c));
  EXPECT_EQ(c.kind, K::kEstop);
  EXPECT_EQ(c.seq, 1u);
  EXPECT_EQ(c.source_pid, ::getpid());
  EXPECT_FALSE(reader.poll(os, c));                            // once
  box.send(K::kResume, drivesim::shm::OperatorSource::kTool);  // at least kMinGapNs later
  ASSERT_TRUE(reader.poll(os, c));
  EXPECT_EQ(c.kind, K::kResume);
  EXPECT_EQ(c.seq, 2u);
  // A second console for the same instance is refused while this one lives.
  EXPECT_THROW(OperatorMailbox second(instance), drivesim::shm::SegmentError);
}

}  // namespace
