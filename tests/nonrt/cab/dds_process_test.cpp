// drivesim-cab-emu --source dds against whole processes: the emulator's closed-loop virtual
// driver reads the vehicle state from the bridge's VehicleState topic (not the core's segment)
// and drives the core through the encoders, the pty and drivesim-cab; drivesim record's CSV
// shows the car pulling away under that driver's throttle. UDP on lo (no iox-roudi needed). No
// timing is asserted.

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "dds_chain.hpp"

namespace fs = std::filesystem;

namespace {

using drivesim::test::DdsChain;
using drivesim::test::DdsChainExtras;
using drivesim::test::DdsChainRun;
using drivesim::test::slurp;

const std::string kBin = DRIVESIM_BIN_DIR;
const std::string kSrc = DRIVESIM_SOURCE_DIR;
const std::string kCab = kSrc + "/config/cab/seed_cab.toml";

// One column of a CSV by its header name.
std::vector<double> column(const fs::path& csv, const std::string& name) {
  std::ifstream in(csv);
  std::string line, cell;
  std::getline(in, line);
  int col = -1, i = 0;
  for (std::stringstream hs(line); std::getline(hs, cell, ','); ++i)
    if (cell == name) col = i;
  std::vector<double> v;
  if (col < 0) return v;
  while (std::getline(in, line)) {
    std::stringstream ls(line);
    for (int c = 0; c <= col && std::getline(ls, cell, ','); ++c) {
    }
    v.push_back(std::stod(cell));
  }
  return v;
}

TEST(CabDdsProcess, VirtualDriverDrivesFromTheVehicleStateTopic) {
  DdsChain chain(kBin, kSrc, "cabdds");
  const std::string sc = kSrc + "/config/scenarios/city-stop-and-go.toml";
  const std::string d = chain.dir().string();
  const std::string emu = kBin + "/drivesim-cab-emu " + chain.peer_dds_options() + " --link " + d +
                          "/cab.pty " + kCab + " " + sc;
  DdsChainExtras x;
  x.core_args = "--scenario " + sc;
  // The host side once the core's segment and the emulator's pty exist; the recorder's tap.
  x.after_core = "w=0; while { [ ! -e /dev/shm/drivesim." + chain.instance() +
                 ".core ] || [ ! -e " + d +
                 "/cab.pty ]; } && [ $w -lt 200 ]; do sleep 0.05; w=$((w+1)); done\n" + kBin +
                 "/drivesim-cab -q --instance " + chain.instance() + " --port " + d +
                 "/cab.pty --backend termios " + kCab + " > cab.log 2>&1 & H=$!\n" + kBin +
                 "/drivesim record -q --instance " + chain.instance() + " --csv " + d +
                 "/t.csv > rec.log 2>&1 & R=$!";
  x.at_end = "wait $H; echo cab=$?; wait $R; echo rec=$?";
  // Two readers (VehicleState, RigStatus).
  const DdsChainRun run = chain.run(emu, 2, 5, "", "", x);
  const std::string all = run.all() + "\n--- cab:\n" + slurp(chain.dir() / "cab.log") +
                          "\n--- rec:\n" + slurp(chain.dir() / "rec.log");
  ASSERT_EQ(run.status("core"), 0) << all;
  ASSERT_EQ(run.status("bridge"), 0) << all;
  ASSERT_EQ(run.status("peer"), 0) << all;
  EXPECT_NE(run.r.out.find("cab=0"), std::string::npos) << all;
  EXPECT_NE(run.peer_err.find("vehicle state from DDS topic drivesim_VehicleState"),
            std::string::npos)
      << all;
  // The emulator ended because the bridge said the core stopped.
  EXPECT_NE(run.peer_err.find("the core stopped; exiting"), std::string::npos) << all;
  // The virtual driver saw the core's state through the topic, thousands of ticks of it.
  std::smatch m;
  ASSERT_TRUE(std::regex_search(
      run.peer_err, m, std::regex(R"(vehicle state: (\d+) reads with a state, newest tick (\d+))")))
      << all;
  const auto reads = std::stoull(m[1]), newest = std::stoull(m[2]);
  EXPECT_GT(reads, 1000u) << all;
  EXPECT_GT(newest, 2000u) << all;  // the core ran 5 s at 1 kHz
  const auto speed = column(chain.dir() / "t.csv", "speed_mps");
  const auto throttle = column(chain.dir() / "t.csv", "throttle");
  ASSERT_GT(speed.size(), 3000u) << all;
  ASSERT_EQ(throttle.size(), speed.size());
  std::size_t pressed = 0;
  for (double t : throttle) pressed += t > 0.02;
  // The virtual driver pulls away towards its 12 m/s target: it can only hold the throttle and
  // then ease off by seeing the speed rise, which it sees through the topic alone.
  EXPECT_GT(pressed, throttle.size() / 4) << all;
  EXPECT_GT(speed.back(), 3.0) << all;
  std::printf(
      "[ figures ] %zu ticks recorded, throttle pressed in %zu, final speed %.2f m/s; "
      "%llu state reads, newest tick %llu\n",
      speed.size(), pressed, speed.back(), reads, newest);
}

}  // namespace
