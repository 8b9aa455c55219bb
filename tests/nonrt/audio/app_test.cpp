// Tests of nonrt/audio/app: drivesim-audio and drivesim-audio-batch as processes.

#include <gtest/gtest.h>
#include <sndfile.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace {

namespace fs = std::filesystem;

struct Result {
  int status = -1;
  std::string output;  // stdout and stderr
};

Result run(const std::string& args) {
  const std::string cmd = "cd " DRIVESIM_SOURCE_DIR " && " DRIVESIM_BIN_DIR "/" + args + " 2>&1";
  Result r;
  std::FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  while (std::fgets(buf, sizeof buf, p)) r.output += buf;
  const int st = ::pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

fs::path temp(const std::string& name) {
  return fs::temp_directory_path() /
         ("drivesim_audio_app_" + std::to_string(::getpid()) + "_" + name);
}

TEST(AudioApp, HelpDocumentsEveryOption) {
  const Result r = run("drivesim-audio --help");
  EXPECT_EQ(r.status, 0);
  for (const char* opt : {"--telemetry", "--out", "--wav-format", "--alsa", "--channels",
                          "--period-ms", "--periods", "--config", "--seed", "--block-ms",
                          "--environment", "--quiet", "--help", "--version", "Live mode"}) {
    EXPECT_NE(r.output.find(opt), std::string::npos) << opt;
  }
}

TEST(AudioApp, MissingColumnIsRefusedNamingFileAndColumn) {
  const fs::path csv = temp("nogear.csv");
  std::ofstream(csv) << "t_s,speed_mps,engine_rpm,throttle,brake\n0,0,800,0,0\n1,1,900,0,0\n";
  const Result r =
      run("drivesim-audio --telemetry " + csv.string() + " --out " + temp("x.wav").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find(csv.string() + ": missing required column 'gear'"), std::string::npos)
      << r.output;
  fs::remove(csv);
}

TEST(AudioApp, ScenarioRunRendersToAWavFile) {
  const fs::path csv = temp("demo.csv"), wav = temp("demo.wav");
  const Result b =
      run("drivesim-audio-batch --scenario config/scenarios/demo.toml --csv " + csv.string());
  ASSERT_EQ(b.status, 0) << b.output;
  const Result a = run("drivesim-audio --telemetry " + csv.string() + " --out " + wav.string());
  ASSERT_EQ(a.status, 0) << a.output;
  EXPECT_NE(a.output.find("rendering 100%"), std::string::npos) << a.output;
  EXPECT_NE(a.output.find("duration      20.000 s"), std::string::npos) << a.output;
  EXPECT_NE(a.output.find("peak"), std::string::npos);
  EXPECT_NE(a.output.find("file          " + wav.string()), std::string::npos) << a.output;
  SF_INFO info{};
  SNDFILE* f = sf_open(wav.c_str(), SFM_READ, &info);
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(info.samplerate, 48000);
  EXPECT_EQ(info.channels, 1);
  EXPECT_EQ(info.frames, 20 * 48000);
  sf_close(f);
  fs::remove(csv);
  fs::remove(wav);
}

TEST(AudioApp, RunWithoutSlipColumnsSaysThereIsNoSqueal) {
  const fs::path csv = temp("noslip.csv"), wav = temp("noslip.wav");
  std::ofstream(csv) << "t_s,speed_mps,engine_rpm,throttle,brake,gear\n0,0,800,0,0,1\n"
                        "0.5,3,2000,1,0,1\n";
  const Result r = run("drivesim-audio -t " + csv.string() + " -o " + wav.string());
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("rendering without tyre squeal"), std::string::npos) << r.output;
  fs::remove(csv);
  fs::remove(wav);
}

}  // namespace
