// drivesim-visual --live --source dds against whole processes: drivesim-core with drivesim-driver
// playing the demo scenario, drivesim-bridge publishing its state, the renderer subscribing (UDP
// on lo, and from a second network namespace across a veth pair). No timing is asserted: frame
// counts, the car's progress as the frames saw it, and the state age's order of magnitude (a
// wrong clock mapping is off by hours); the figures are printed.

#include <gtest/gtest.h>

#include <filesystem>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "dds_chain.hpp"
#include "drivesim/dds/dds.hpp"

namespace fs = std::filesystem;

namespace {

using drivesim::test::DdsChain;
using drivesim::test::DdsChainRun;
using drivesim::test::VethNamespace;

const std::string kBin = DRIVESIM_BIN_DIR;
const std::string kSrc = DRIVESIM_SOURCE_DIR;
const std::string kScenario = kSrc + "/config/scenarios/demo.toml";

struct ProgressLine {
  unsigned long long frame, tick;
  double x_m, y_m, age_ms;
};

// The renderer's "  frame N  tick T  x X y Y m  state age A ms ..." lines.
std::vector<ProgressLine> progress_of(const std::string& err) {
  std::vector<ProgressLine> v;
  static const std::regex re(
      R"(frame (\d+)  tick (\d+)  x (-?[0-9.]+) y (-?[0-9.]+) m  state age ([0-9.]+) ms)");
  std::istringstream in(err);
  std::string line;
  while (std::getline(in, line)) {
    std::smatch m;
    if (std::regex_search(line, m, re))
      v.push_back({std::stoull(m[1]), std::stoull(m[2]), std::stod(m[3]), std::stod(m[4]),
                   std::stod(m[5])});
  }
  return v;
}

std::size_t pngs_in(const fs::path& dir) {
  std::size_t n = 0;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) n += e.path().extension() == ".png";
  return n;
}

// The checks both tests share: exits, frames, the camera following the car, the state's age.
void expect_followed_the_car(const DdsChainRun& run, const fs::path& frames) {
  const std::string all = run.all();
  ASSERT_EQ(run.status("core"), 0) << all;
  ASSERT_EQ(run.status("bridge"), 0) << all;
  ASSERT_EQ(run.status("peer"), 0) << all;
  EXPECT_NE(run.peer_err.find("vehicle state from DDS topic drivesim_VehicleState"),
            std::string::npos)
      << all;
  // It ends because the bridge says the core stopped (or its samples stopped), not by a timeout.
  EXPECT_NE(run.peer_out.find("ended: the core stopped"), std::string::npos) << all;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(run.peer_out, m, std::regex(R"(live: (\d+) frames)"))) << all;
  const auto frames_drawn = std::stoull(m[1]);
  EXPECT_GT(frames_drawn, 10u) << all;
  EXPECT_EQ(pngs_in(frames), frames_drawn) << all;
  // The demo pulls away: the pose the frames were drawn from moves forward with the car.
  const auto p = progress_of(run.peer_err);
  ASSERT_GE(p.size(), 2u) << all;
  EXPECT_GT(p.back().tick, p.front().tick) << all;
  EXPECT_GT(p.back().x_m - p.front().x_m, 0.5) << all;
  // The age of a state from the topic: from the bridge's write time, on this host's clock.
  ASSERT_TRUE(std::regex_search(
      run.peer_out, m,
      std::regex(R"(state age at display \[ms\]: n \d+  min (-?[0-9.]+)  avg (-?[0-9.]+))")))
      << all;
  const double min_ms = std::stod(m[1]), avg_ms = std::stod(m[2]);
  EXPECT_GE(min_ms, 0.0) << all;
  EXPECT_LT(avg_ms, 10000.0) << all;
  std::printf(
      "[ figures ] %llu frames; car x %.1f → %.1f m over ticks %llu → %llu; state age at "
      "display min %.1f avg %.1f ms\n%s",
      frames_drawn, p.front().x_m, p.back().x_m, p.front().tick, p.back().tick, min_ms, avg_ms,
      run.peer_out.c_str());
}

std::string visual_cmd(const std::string& prefix, const std::string& dds_options,
                       const fs::path& frames) {
  return prefix + kBin + "/drivesim-visual --live " + dds_options + " --wait 30 --scenario " +
         kScenario + " --size 64x48 --fps 10 --out " + frames.string();
}

TEST(VisualDdsProcess, RendersTheBridgesTopicsUntilTheCoreStops) {
  DdsChain chain(kBin, kSrc, "visdds");
  const fs::path frames = chain.dir() / "frames";
  // Two readers: VehicleState and RigStatus.
  const DdsChainRun run =
      chain.run(visual_cmd("", chain.peer_dds_options(), frames), 2, 6, kScenario);
  expect_followed_the_car(run, frames);
}

// The same through iceoryx shared memory (config/dds/loopback.xml): skipped (77) when iox-roudi
// is not running (scripts/test starts it).
TEST(VisualDdsProcess, RendersTheBridgesTopicsThroughSharedMemory) {
  std::string why;
  if (!drivesim::dds::roudi_running(&why))
    drivesim::test::skip_test("iox-roudi is not running (" + why +
                              "; scripts/test starts it: iox-roudi -c config/iceoryx/roudi.toml)");
  DdsChain chain(kBin, kSrc, "visshm");
  chain.set_config(kSrc + "/config/dds/loopback.xml");
  const fs::path frames = chain.dir() / "frames";
  const DdsChainRun run =
      chain.run(visual_cmd("", chain.peer_dds_options(), frames), 2, 6, kScenario);
  expect_followed_the_car(run, frames);
  EXPECT_NE(run.peer_err.find("(shared memory through iox-roudi)"), std::string::npos) << run.all();
}

// The renderer in a second network namespace (its own network stack, reached only through the
// veth pair), the core, driver and bridge in this one: the topics cross the pair by UDP.
TEST(VisualDdsProcess, RendersFromASecondNetworkNamespace) {
  DdsChain chain(kBin, kSrc, "visns");
  VethNamespace ns(kSrc, chain.dir());
  const fs::path frames = chain.dir() / "frames";
  const DdsChainRun run =
      chain.run(visual_cmd(ns.exec_prefix(), chain.peer_dds_options(ns.ns_config()), frames), 2, 6,
                kScenario, ns.root_config());
  expect_followed_the_car(run, frames);
  EXPECT_NE(run.peer_err.find(ns.ns_config()), std::string::npos) << run.all();
}

TEST(VisualDdsProcess, UsageErrorsNameTheOption) {
  using drivesim::test::sh;
  auto r = sh(kBin + "/drivesim-visual --live --source udp --scenario " + kScenario);
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_NE(r.out.find("--source wants shm or dds, not 'udp'"), std::string::npos) << r.out;
  r = sh(kBin + "/drivesim-visual --live --source dds --dds-domain 231 --scenario " + kScenario);
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_NE(r.out.find("--dds-domain wants a domain id 0 … 230, not '231'"), std::string::npos)
      << r.out;
  // A missing configuration file is refused by name before any DDS traffic.
  r = sh(kBin + "/drivesim-visual --live --source dds --dds-config /nonexistent.xml --scenario " +
         kScenario);
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("/nonexistent.xml"), std::string::npos) << r.out;
  r = sh(kBin + "/drivesim-visual --help");
  EXPECT_EQ(r.status, 0);
  for (const char* o : {"--source shm|dds", "--dds-config FILE", "--dds-domain N"})
    EXPECT_NE(r.out.find(o), std::string::npos) << o;
}

}  // namespace
