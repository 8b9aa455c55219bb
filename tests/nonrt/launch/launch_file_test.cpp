// The launch file: start order from the dependencies, variables, and each rule broken refused
// with the file, line and field named.

#include "drivesim/launch/launch_file.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "drivesim/config/reader.hpp"

namespace {

namespace fs = std::filesystem;
using namespace drivesim::launch;

struct TempDir {
  fs::path dir;
  TempDir() {
    char t[] = "/tmp/drivesim-launch-file-test.XXXXXX";
    dir = ::mkdtemp(t);
    fs::create_directories(dir / "config/launch");
  }
  ~TempDir() { fs::remove_all(dir); }
  fs::path write(const std::string& text) {
    const fs::path f = dir / "config/launch/test.toml";
    std::ofstream(f) << text;
    return f;
  }
};

LaunchSpec load(const fs::path& f, LaunchOverrides ov = {}) {
  return load_launch_file(f, ov, "/run/x");
}

std::string error_of(const fs::path& f) {
  try {
    load(f);
  } catch (const drivesim::config::ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(LaunchFile, OrderFollowsDependenciesElseFileOrder) {
  TempDir t;
  const auto f = t.write(R"(
[launch]
instance = "x1"
[service.cab]
command = ["/bin/sleep", "${instance}"]
requires = ["core"]
after = ["emu"]
[service.emu]
command = ["/bin/sleep", "${config}/a", "${run_dir}"]
[service.core]
command = ["sleep", "1"]
type = "notify"
watchdog_s = 2
restart = "always"
)");
  const LaunchSpec s = load(f);
  ASSERT_EQ(s.services.size(), 3u);
  EXPECT_EQ(s.services[0].name, "emu");
  EXPECT_EQ(s.services[1].name, "core");
  EXPECT_EQ(s.services[2].name, "cab");
  EXPECT_EQ(s.services[2].argv[1], "x1");
  EXPECT_EQ(s.services[0].argv[1], (t.dir / "config").string() + "/a");
  EXPECT_EQ(s.services[0].argv[2], "/run/x");
  EXPECT_EQ(s.services[1].argv[0].front(), '/');  // resolved in $PATH
  EXPECT_EQ(s.services[1].type, ServiceType::kNotify);
  EXPECT_EQ(s.services[1].restart, RestartPolicy::kAlways);
  EXPECT_DOUBLE_EQ(s.services[1].watchdog_s, 2);
  EXPECT_EQ(s.log_dir, fs::current_path() / "out/launch/x1");
  LaunchOverrides ov;
  ov.instance = "y2";
  EXPECT_EQ(load(f, ov).services[2].argv[1], "y2");
}

struct BadCase {
  const char* body;
  const char* where;  // "test.toml:LINE" and the field
  const char* field;
  const char* rule;
};

TEST(LaunchFile, EachBrokenRuleNamesFileLineAndField) {
  const BadCase cases[] = {
      {"[service.a]\ncommand = [\"/bin/true\"]\nrestrat = \"no\"\n", "test.toml:3",
       "service.a.restrat", "unknown key"},
      {"[service.a]\ncommand = [\"/bin/true\"]\ntype = \"forking\"\n", "test.toml:3",
       "service.a.type", "forking"},
      {"[service.a]\ncommand = [\"/bin/true\"]\nrequires = [\"b\"]\n", "test.toml:3",
       "service.a.requires[0]", "not a service of this file"},
      {"[service.a]\ncommand = [\"/bin/true\"]\nafter = [\"b\"]\n[service.b]\ncommand = "
       "[\"/bin/true\"]\nafter = [\"a\"]\n",
       "test.toml:", "service.a", "dependency cycle among: a, b"},
      {"[service.a]\ncommand = [\"/nonexistent/prog\"]\n", "test.toml:2", "service.a.command[0]",
       "not found"},
      {"[service.a]\ncommand = [\"/bin/true\"]\nwatchdog_s = 1\n", "test.toml:3",
       "service.a.watchdog_s", "needs type = \"notify\""},
      {"[service.a]\ncommand = [\"/bin/true\", \"${foo}\"]\n", "test.toml:2",
       "service.a.command[1]", "unknown variable ${foo}"},
      {"[service.a]\ncommand = []\n", "test.toml:2", "service.a.command", "at least 1"},
      {"[service.a]\ncommand = [\"/bin/true\"]\nrestart_delay_s = -1\n", "test.toml:3",
       "service.a.restart_delay_s", ""},
      {"[service.a]\ncommand = [\"/bin/true\"]\nstart_limit_burst = 0\n", "test.toml:3",
       "service.a.start_limit_burst", ""},
      {"[launch]\ninstance = \"a b\"\n[service.a]\ncommand = [\"/bin/true\"]\n", "test.toml:2",
       "launch.instance", ""},
      {"[launch]\n", "test.toml", "service", ""},
  };
  for (const auto& c : cases) {
    TempDir t;
    const std::string e = error_of(t.write(c.body));
    SCOPED_TRACE(c.body);
    EXPECT_NE(e.find(c.where), std::string::npos) << e;
    EXPECT_NE(e.find(c.field), std::string::npos) << e;
    EXPECT_NE(e.find(c.rule), std::string::npos) << e;
    std::printf("%s\n", e.c_str());
  }
}

TEST(LaunchFile, ShippedSimLaunchLoads) {
  LaunchOverrides ov;
  ov.bin_dir = DRIVESIM_BIN_DIR;
  const fs::path f = fs::path(DRIVESIM_SOURCE_DIR) / "config/launch/sim.toml";
  for (const char* prog : {"drivesim-core", "drivesim-rig-sim", "drivesim-daq", "drivesim-cab-emu",
                           "drivesim-cab", "drivesim-audio"}) {
    if (!fs::exists(ov.bin_dir / prog)) GTEST_SKIP() << prog << " not built in " << ov.bin_dir;
  }
  const LaunchSpec s = load(f, ov);
  std::string order;
  for (const auto& x : s.services) order += x.name + " ";
  EXPECT_EQ(order, "core rig-sim daq cab-emu cab audio ");
  EXPECT_EQ(s.services[0].type, ServiceType::kNotify);
  EXPECT_GT(s.services[0].watchdog_s, 0);
}

}  // namespace

namespace {

// One key of a unit file's [Service] section ("" when absent).
std::string unit_key(const fs::path& unit, const std::string& key) {
  std::ifstream f(unit);
  std::string line, value;
  while (std::getline(f, line)) {
    if (line.rfind(key + "=", 0) == 0) value = line.substr(key.size() + 1);
  }
  return value;
}

double seconds_of(const std::string& v) {  // "2s", "1s", "500ms"
  if (v.size() > 2 && v.substr(v.size() - 2) == "ms")
    return std::stod(v.substr(0, v.size() - 2)) / 1000;
  return std::stod(v.substr(0, v.size() - (v.back() == 's' ? 1 : 0)));
}

// The shipped launch file and the systemd units agree on type, watchdog, restart policy and
// delay, service by service (the launch file's services are the units' programs).
TEST(LaunchFile, SimLaunchMirrorsTheUnits) {
  LaunchOverrides ov;
  ov.bin_dir = DRIVESIM_BIN_DIR;
  for (const char* prog : {"drivesim-core", "drivesim-rig-sim", "drivesim-daq", "drivesim-cab-emu",
                           "drivesim-cab", "drivesim-audio"}) {
    if (!fs::exists(ov.bin_dir / prog)) GTEST_SKIP() << prog << " not built in " << ov.bin_dir;
  }
  const fs::path src = DRIVESIM_SOURCE_DIR;
  const LaunchSpec s = load(src / "config/launch/sim.toml", ov);
  for (const auto& svc : s.services) {
    const fs::path unit = src / "systemd" / ("drivesim-" + svc.name + "@.service");
    SCOPED_TRACE(unit.string());
    ASSERT_TRUE(fs::exists(unit));
    EXPECT_EQ(unit_key(unit, "Restart"), to_string(svc.restart));
    EXPECT_DOUBLE_EQ(seconds_of(unit_key(unit, "RestartSec")), svc.restart_delay_s);
    // drivesim-daq does not send READY=1 yet (docs/systemd.md): the launch file runs it simple
    // until it does; its unit is already Type=notify.
    if (svc.name == "daq" && svc.type == ServiceType::kSimple) {
      std::printf("note: daq is type simple in the launch file, Type=%s in its unit\n",
                  unit_key(unit, "Type").c_str());
      continue;
    }
    EXPECT_EQ(unit_key(unit, "Type"), to_string(svc.type));
    const std::string wd = unit_key(unit, "WatchdogSec");
    EXPECT_DOUBLE_EQ(wd.empty() ? 0.0 : seconds_of(wd), svc.watchdog_s);
  }
}

}  // namespace
