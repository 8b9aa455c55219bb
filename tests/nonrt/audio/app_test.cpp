// Tests of nonrt/audio/app: drivesim-audio as a process, on its own and on `drivesim offline`
// output (the live mode against a real core is in live_process_test.cpp).

#include <gtest/gtest.h>
#include <sndfile.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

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
  for (const char* opt :
       {"--telemetry",     "--out",     "--wav-format", "--alsa",    "--channels",
        "--period-ms",     "--periods", "--config",     "--seed",    "--block-ms",
        "--environment",   "--quiet",   "--help",       "--version", "--live",
        "--instance",      "--wait",    "--duration",   "Live mode", "Offline mode",
        "drivesim offline"}) {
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

// The WAV's RMS in dBFS (and its frame count and rate).
struct WavInfo {
  int rate = 0, channels = 0;
  long long frames = 0;
  double rms_dbfs = -200.0;
};
WavInfo read_wav(const fs::path& wav) {
  WavInfo w;
  SF_INFO info{};
  SNDFILE* f = sf_open(wav.c_str(), SFM_READ, &info);
  if (!f) return w;
  w.rate = info.samplerate;
  w.channels = info.channels;
  w.frames = info.frames;
  std::vector<float> x(static_cast<std::size_t>(info.frames) *
                       static_cast<std::size_t>(info.channels));
  const auto n = sf_readf_float(f, x.data(), info.frames);
  sf_close(f);
  double e = 0.0;
  for (sf_count_t i = 0; i < n * info.channels; ++i)
    e += double(x[std::size_t(i)]) * x[std::size_t(i)];
  if (n > 0 && e > 0.0) w.rms_dbfs = 10.0 * std::log10(e / double(n * info.channels));
  return w;
}

// The core's batch run writes the CSV drivesim-audio reads: the column names match.
TEST(AudioApp, DrivesimOfflineRunRendersToAWavFile) {
  const fs::path dir = temp("offline"), wav = temp("offline.wav");
  fs::remove_all(dir);
  const Result b =
      run("drivesim offline -q --vehicle config/vehicles/acura_tsx_lumped16.toml "
          "--scenario config/scenarios/demo.toml --duration 5 --out " +
          dir.string());
  ASSERT_EQ(b.status, 0) << b.output;
  const Result a = run("drivesim-audio --telemetry " + (dir / "telemetry.csv").string() +
                       " --out " + wav.string());
  ASSERT_EQ(a.status, 0) << a.output;
  EXPECT_NE(a.output.find("rendering 100%"), std::string::npos) << a.output;
  EXPECT_NE(a.output.find("duration      5.000 s (240000 samples"), std::string::npos) << a.output;
  EXPECT_EQ(a.output.find("without tyre squeal"), std::string::npos) << a.output;
  EXPECT_NE(a.output.find("file          " + wav.string()), std::string::npos) << a.output;
  const WavInfo w = read_wav(wav);
  EXPECT_EQ(w.rate, 48000);
  EXPECT_EQ(w.channels, 1);
  EXPECT_EQ(w.frames, 5 * 48000);
  EXPECT_GT(w.rms_dbfs, -40.0) << a.output;  // the pull-away: engine and wheelspin
  EXPECT_LT(w.rms_dbfs, -3.0) << a.output;
  fs::remove_all(dir);
  fs::remove(wav);
}

// The scenario's [environment] ambience_level sets the environment sound; --environment wins.
TEST(AudioApp, TheScenarioSetsTheEnvironmentSound) {
  const fs::path dir = temp("ambience");
  fs::remove_all(dir);
  fs::create_directories(dir);
  const Result b = run("drivesim offline -q --scenario config/scenarios/city-stop-and-go.toml "
                       "--duration 2 --no-motion --out " + dir.string());
  ASSERT_EQ(b.status, 0) << b.output;
  const std::string csv = (dir / "telemetry.csv").string();
  // The environment line of the summary: "environment  -46.4 dBFS".
  auto env_dbfs = [](const std::string& out) {
    const auto at = out.find("environment ");
    return at == std::string::npos ? 1e9 : std::stod(out.substr(out.find_first_not_of(' ', at + 12)));
  };
  const Result quiet = run("drivesim-audio --environment 0.05 --telemetry " + csv + " --out " +
                           (dir / "a.wav").string());
  const Result city = run("drivesim-audio --scenario config/scenarios/city-stop-and-go.toml "
                          "--telemetry " + csv + " --out " + (dir / "b.wav").string());
  const Result over = run("drivesim-audio --scenario config/scenarios/city-stop-and-go.toml "
                          "--environment 0.05 --telemetry " + csv + " --out " +
                          (dir / "c.wav").string());
  ASSERT_EQ(quiet.status, 0) << quiet.output;
  ASSERT_EQ(city.status, 0) << city.output;
  ASSERT_EQ(over.status, 0) << over.output;
  // 0.6 (the city at night) against 0.05: about 20·log10(12) ≈ 21.6 dB louder.
  EXPECT_NEAR(env_dbfs(city.output) - env_dbfs(quiet.output), 21.6, 1.5)
      << city.output << quiet.output;
  EXPECT_NEAR(env_dbfs(over.output), env_dbfs(quiet.output), 0.05) << over.output;
  const Result bad = run("drivesim-audio --scenario /nonexistent.toml --telemetry " + csv +
                         " --out " + (dir / "d.wav").string());
  EXPECT_EQ(bad.status, 2) << bad.output;
  EXPECT_NE(bad.output.find("/nonexistent.toml"), std::string::npos) << bad.output;
  fs::remove_all(dir);
}

TEST(AudioApp, ModeUsageErrorsAndNoCore) {
  const fs::path wav = temp("nocore.wav");
  Result r = run("drivesim-audio --live --telemetry x.csv --out " + wav.string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("exclude each other"), std::string::npos) << r.output;
  r = run("drivesim-audio --out " + wav.string());
  EXPECT_EQ(r.status, 2) << r.output;
  r = run("drivesim-audio --telemetry x.csv --duration 3 --out " + wav.string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("--duration is for --live"), std::string::npos) << r.output;
  r = run("drivesim-audio --live --instance 'bad/name' --out " + wav.string());
  EXPECT_EQ(r.status, 2) << r.output;
  const std::string inst = "audionocore" + std::to_string(::getpid());
  r = run("drivesim-audio --live --wait 0 --instance " + inst + " --out " + wav.string());
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("no running drivesim-core for instance '" + inst + "'"),
            std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(wav));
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
