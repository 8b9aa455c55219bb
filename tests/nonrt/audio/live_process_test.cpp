// drivesim-audio --live against whole processes: drivesim-core (live, wall-clock time) with
// drivesim-driver playing the demo scenario. No timing assertions beyond generous bounds on the
// WAV's length: only exit codes, the summary and the file's contents.

#include <gtest/gtest.h>
#include <sndfile.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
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

class AudioLiveProcess : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/drivesim-audio-live-XXXXXX";
    dir_ = mkdtemp(tmpl);
    instance_ = "audio" + std::to_string(::getpid());
  }
  void TearDown() override {
    fs::remove_all(dir_);
    fs::remove("/dev/shm/drivesim." + instance_ + ".core");
  }
  fs::path dir_;
  std::string instance_;
};

// The shipped rig with the lumped 16-DOF vehicle (it has an engine): paths are absolute.
fs::path write_lumped16_rig(const fs::path& dir) {
  const fs::path rig = dir / "rig.toml";
  const std::string c = kSrc + "/config/";
  std::ofstream(rig) << "[rig]\nname = \"audio live test\"\nthreads = \"" << c
                     << "threads.toml\"\nvehicle = \"" << c
                     << "vehicles/acura_tsx_lumped16.toml\"\nscenario = \"" << c
                     << "scenarios/demo.toml\"\n[rt]\nrequire_rt = false\n"
                        "[motion]\nplatform = \""
                     << c << "platform/seed_6dof.toml\"\n";
  return rig;
}

TEST_F(AudioLiveProcess, RendersARunningCoreUntilItStops) {
  const fs::path wav = dir_ / "live.wav";
  const fs::path rig = write_lumped16_rig(dir_);
  const std::string core = kBin + "/drivesim-core --config " + rig.string() + " --instance " +
                           instance_ + " --duration 4 > " + (dir_ / "core.log").string() +
                           " 2>&1 &";
  const std::string drv = kBin + "/drivesim-driver -q --instance " + instance_ + " " + kSrc +
                          "/config/scenarios/demo.toml > " + (dir_ / "driver.log").string() +
                          " 2>&1 &";
  // drivesim-audio waits for the segment and the first published state itself (--wait).
  const std::string aud = "cd " + kSrc + " && " + kBin + "/drivesim-audio -q --live --instance " +
                          instance_ + " --wait 20 --environment 0 --out " + wav.string();
  const Result r = sh("sh -c '" + core + " " + drv + " " + aud + "; wait'");
  ASSERT_EQ(r.status, 0) << r.out << slurp(dir_ / "core.log") << slurp(dir_ / "driver.log");
  EXPECT_NE(r.out.find("ended: the core stopped"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("no engine sound"), std::string::npos) << r.out;

  SF_INFO info{};
  SNDFILE* f = sf_open(wav.c_str(), SFM_READ, &info);
  ASSERT_NE(f, nullptr) << r.out;
  EXPECT_EQ(info.samplerate, 48000);
  EXPECT_EQ(info.channels, 1);
  // About the core's 4 s; generous bounds (start-up, a loaded machine).
  EXPECT_GT(info.frames, 0) << r.out;
  EXPECT_LT(info.frames, 10 * 48000) << r.out;
  std::vector<float> x(static_cast<std::size_t>(info.frames));
  const sf_count_t n = sf_readf_float(f, x.data(), info.frames);
  sf_close(f);
  ASSERT_EQ(n, info.frames);
  double e = 0.0;
  for (float v : x) e += static_cast<double>(v) * v;
  const double rms_dbfs = 10.0 * std::log10(std::max(e, 1e-30) / static_cast<double>(n));
  // Not silent, with the ambience off: the engine idling and the pull-away.
  EXPECT_GT(rms_dbfs, -50.0) << r.out;
  std::printf("[ figures ] live WAV %.3f s, RMS %.1f dBFS\n",
              static_cast<double>(info.frames) / 48000.0, rms_dbfs);
}

// --duration ends the rendering early; SIGTERM ends it cleanly, the WAV file closed and valid.
TEST_F(AudioLiveProcess, EndsAtTheDurationAndOnSigterm) {
  const fs::path rig = write_lumped16_rig(dir_);
  const fs::path a = dir_ / "a.wav", b = dir_ / "b.wav";
  const std::string core = kBin + "/drivesim-core --config " + rig.string() + " --instance " +
                           instance_ + " --duration 5 > " + (dir_ / "core.log").string() +
                           " 2>&1 &";
  const std::string aud = "cd " + kSrc + " && " + kBin + "/drivesim-audio -q --live --instance " +
                          instance_ + " --wait 20 ";
  const Result r =
      sh("sh -c '" + core + " " + aud + "--duration 1 --out " + a.string() + " && (" + aud +
         "--out " + b.string() + " & p=$!; sleep 1; kill -TERM $p; wait $p); wait'");
  ASSERT_EQ(r.status, 0) << r.out << slurp(dir_ / "core.log");
  EXPECT_NE(r.out.find("ended: duration reached"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("ended: signalled"), std::string::npos) << r.out;
  for (const fs::path& wav : {a, b}) {
    SF_INFO info{};
    SNDFILE* f = sf_open(wav.c_str(), SFM_READ, &info);
    ASSERT_NE(f, nullptr) << wav << r.out;
    sf_close(f);
    EXPECT_EQ(info.samplerate, 48000);
    EXPECT_GT(info.frames, 0) << wav;
    EXPECT_LT(info.frames, 5 * 48000) << wav;
    if (wav == a) {
      EXPECT_EQ(info.frames, 48000);  // --duration 1: exactly 1 s of audio
    }
  }
}

}  // namespace
