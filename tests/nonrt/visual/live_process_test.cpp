// drivesim-visual --live against whole processes: drivesim-core (live, wall-clock time) with
// drivesim-driver playing the demo scenario. No timing assertions: exit codes, the summary and
// the frames written.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include "process.hpp"

namespace fs = std::filesystem;

namespace {

using drivesim::test::Result;
using drivesim::test::sh;
using drivesim::test::slurp;

const std::string kBin = DRIVESIM_BIN_DIR;
const std::string kSrc = DRIVESIM_SOURCE_DIR;

TEST(VisualLiveProcess, RendersARunningCoreUntilItStops) {
  char tmpl[] = "/tmp/drivesim-visual-live-XXXXXX";
  const fs::path dir = mkdtemp(tmpl);
  const std::string instance = "visual" + std::to_string(::getpid());
  const fs::path rig = dir / "rig.toml";
  const std::string c = kSrc + "/config/";
  std::ofstream(rig) << "[rig]\nname = \"visual live test\"\nthreads = \"" << c
                     << "threads.toml\"\nvehicle = \"" << c
                     << "vehicles/acura_tsx.toml\"\nscenario = \"" << c
                     << "scenarios/demo.toml\"\n[rt]\nrequire_rt = false\n";
  const std::string core = kBin + "/drivesim-core --config " + rig.string() + " --instance " +
                           instance + " --duration 4 > " + (dir / "core.log").string() + " 2>&1 &";
  const std::string drv = kBin + "/drivesim-driver -q --instance " + instance + " " + c +
                          "scenarios/demo.toml > " + (dir / "driver.log").string() + " 2>&1 &";
  const std::string vis =
      kBin + "/drivesim-visual -q --live --instance " + instance + " --wait 20 --scenario " + c +
      "scenarios/demo.toml --size 64x48 --fps 20 --out " + (dir / "frames").string();
  const Result r = sh("sh -c '" + core + " " + drv + " " + vis + "; wait'");
  fs::remove("/dev/shm/drivesim." + instance + ".core");
  ASSERT_EQ(r.status, 0) << r.out << slurp(dir / "core.log") << slurp(dir / "driver.log");
  EXPECT_NE(r.out.find("ended: the core stopped"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("prediction on"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("# state age at display [ms]"), std::string::npos) << r.out;
  std::size_t frames = 0;
  for (const auto& e : fs::directory_iterator(dir / "frames"))
    frames += e.path().extension() == ".png";
  EXPECT_GT(frames, 10u) << r.out;
  std::printf("[ figures ] %s", r.out.c_str());
  fs::remove_all(dir);
}

}  // namespace
