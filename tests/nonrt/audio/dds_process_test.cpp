// drivesim-audio --live --source dds against whole processes: drivesim-core with drivesim-driver
// playing the demo scenario, drivesim-bridge publishing its state, the audio renderer
// subscribing (UDP on lo). No timing is asserted: exit codes, the summary, the WAV's contents.

#include <gtest/gtest.h>
#include <sndfile.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <regex>
#include <string>
#include <vector>

#include "dds_chain.hpp"

namespace fs = std::filesystem;

namespace {

using drivesim::test::DdsChain;
using drivesim::test::DdsChainRun;

const std::string kBin = DRIVESIM_BIN_DIR;
const std::string kSrc = DRIVESIM_SOURCE_DIR;

TEST(AudioDdsProcess, RendersAWavFromTheVehicleStateTopic) {
  DdsChain chain(kBin, kSrc, "auddds");
  const fs::path wav = chain.dir() / "live.wav";
  const std::string audio = kBin + "/drivesim-audio --live " + chain.peer_dds_options() +
                            " --wait 30 --environment 0 --out " + wav.string();
  // Two readers (VehicleState, RigStatus); the shipped rig's vehicle has an engine.
  const DdsChainRun run = chain.run(audio, 2, 4, kSrc + "/config/scenarios/demo.toml");
  const std::string all = run.all();
  ASSERT_EQ(run.status("core"), 0) << all;
  ASSERT_EQ(run.status("bridge"), 0) << all;
  ASSERT_EQ(run.status("peer"), 0) << all;
  EXPECT_NE(run.peer_err.find("live from DDS topic drivesim_VehicleState"), std::string::npos)
      << all;
  EXPECT_NE(run.peer_out.find("ended: the core stopped"), std::string::npos) << all;
  EXPECT_EQ(run.peer_out.find("no engine sound"), std::string::npos) << all;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(
      run.peer_out, m,
      std::regex(R"(core ticks    (\d+) \.\. (\d+); (\d+) blocks, (\d+) with a new state)")))
      << all;
  const auto first = std::stoull(m[1]), last = std::stoull(m[2]), fresh = std::stoull(m[4]);
  EXPECT_GT(last, first + 1000) << all;  // the core ran 4 s at 1 kHz: thousands of ticks seen
  EXPECT_GT(fresh, 100u) << all;

  SF_INFO info{};
  SNDFILE* f = sf_open(wav.c_str(), SFM_READ, &info);
  ASSERT_NE(f, nullptr) << all;
  EXPECT_EQ(info.samplerate, 48000);
  EXPECT_GT(info.frames, 0) << all;
  EXPECT_LT(info.frames, 10 * 48000) << all;
  std::vector<float> x(static_cast<std::size_t>(info.frames));
  const sf_count_t n = sf_readf_float(f, x.data(), info.frames);
  sf_close(f);
  ASSERT_EQ(n, info.frames);
  double e = 0.0;
  for (float v : x) e += static_cast<double>(v) * v;
  const double rms_dbfs = 10.0 * std::log10(std::max(e, 1e-30) / static_cast<double>(n));
  EXPECT_GT(rms_dbfs, -50.0) << all;  // the engine idling and pulling away, ambience off
  std::printf("[ figures ] WAV %.3f s, RMS %.1f dBFS, ticks %llu .. %llu, %llu fresh blocks\n",
              static_cast<double>(info.frames) / 48000.0, rms_dbfs, first, last, fresh);
}

TEST(AudioDdsProcess, SourceOptionsAreForLiveOnly) {
  using drivesim::test::sh;
  auto r = sh(kBin + "/drivesim-audio --telemetry x.csv --out x.wav --source dds");
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_NE(r.out.find("is for --live"), std::string::npos) << r.out;
  r = sh(kBin + "/drivesim-audio --live --source tcp --out x.wav");
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_NE(r.out.find("--source: 'tcp' is not shm or dds"), std::string::npos) << r.out;
}

}  // namespace
