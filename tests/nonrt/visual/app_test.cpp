// drivesim-visual as a process: --help documents every option, usage errors exit 2, an offline
// run of a small recorded run writes its frames and a summary.

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "drivesim/visual/image.hpp"

namespace {

namespace fs = std::filesystem;

struct ProcResult {
  int status = -1;
  std::string out;
};

ProcResult run(const std::string& args) {
  const std::string cmd = std::string(DRIVESIM_BIN_DIR) + "/drivesim-visual " + args + " 2>&1";
  ProcResult r;
  FILE* p = popen(cmd.c_str(), "r");
  std::array<char, 4096> buf{};
  while (fgets(buf.data(), buf.size(), p)) r.out += buf.data();
  const int st = pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

const std::string kScenario = std::string(DRIVESIM_SOURCE_DIR) + "/config/scenarios/demo.toml";

TEST(App, HelpDocumentsEveryOption) {
  const ProcResult r = run("--help");
  EXPECT_EQ(r.status, 0);
  for (const char* o : {"--scenario",   "--telemetry",
                        "--out",        "--fps",
                        "--size",       "--fov",
                        "--channels",   "--eye",
                        "--fog",        "--no-fog",
                        "--night",      "--day",
                        "--from",       "--duration",
                        "--no-video",   "--no-hood",
                        "--database",   "--live",
                        "--instance",   "--wait",
                        "--no-predict", "--display-latency-ms",
                        "--histogram",  "--quiet",
                        "--display",    "--version"}) {
    EXPECT_NE(r.out.find(o), std::string::npos) << o;
  }
}

TEST(App, UsageErrorsExit2) {
  EXPECT_EQ(run("").status, 2);
  EXPECT_EQ(run("--scenario " + kScenario).status, 2);  // neither offline nor live
  EXPECT_EQ(run("--scenario " + kScenario + " --telemetry x.csv --out /tmp/x --size 10").status, 2);
  EXPECT_EQ(run("--scenario " + kScenario + " --telemetry x.csv --out /tmp/x --fog 0").status, 2);
  EXPECT_EQ(run("--scenario " + kScenario + " --telemetry x.csv --out /tmp/x --display gbm").status,
            2);
  const ProcResult bad = run("--scenario /nonexistent.toml --telemetry x.csv --out /tmp/x");
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.out.find("nonexistent.toml"), std::string::npos) << bad.out;
}

TEST(App, OfflineRunWritesFramesAndASummary) {
  const fs::path dir = fs::temp_directory_path() / "drivesim_visual_app_test";
  fs::remove_all(dir);
  fs::create_directories(dir);
  {
    std::ofstream csv(dir / "telemetry.csv");
    csv << "t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad,speed_mps\n";
    for (int i = 1; i <= 1000; ++i) {
      const double t = i * 1e-3;
      csv << t << "," << 10 * t << ",0,0.58,0,0,0,10\n";
    }
  }
  const ProcResult r = run(
      "--scenario " + kScenario + " --telemetry " + (dir / "telemetry.csv").string() + " --out " +
      (dir / "frames").string() + " --fps 10 --size 80x60 --night --fog 300 --no-video");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("11 frames"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("frames/s"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("night, fog 300 m"), std::string::npos) << r.out;
  for (int k = 0; k <= 10; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%05d.png", k);
    ASSERT_TRUE(fs::exists(dir / "frames" / name)) << name;
  }
  const drivesim::visual::Image img = drivesim::visual::read_png(dir / "frames/frame_00000.png");
  EXPECT_EQ(img.width, 80);
  EXPECT_EQ(img.height, 60);
  EXPECT_FALSE(fs::exists(dir / "frames/frame_00011.png"));
}

// The contract with drivesim offline: its DIR/telemetry.csv renders as it is.
TEST(App, RendersDrivesimOfflineOutput) {
  const fs::path dir = fs::temp_directory_path() / "drivesim_visual_app_offline";
  fs::remove_all(dir);
  const std::string scen =
      std::string(DRIVESIM_SOURCE_DIR) + "/config/scenarios/iso3888-1-double-lane-change.toml";
  const std::string off = std::string(DRIVESIM_BIN_DIR) + "/drivesim offline --scenario " + scen +
                          " --duration 2 --no-motion --out " + (dir / "run").string() + " 2>&1";
  FILE* p = popen(off.c_str(), "r");
  std::array<char, 4096> buf{};
  std::string log;
  while (fgets(buf.data(), buf.size(), p)) log += buf.data();
  ASSERT_EQ(pclose(p), 0) << log;
  const ProcResult r =
      run("--scenario " + scen + " --telemetry " + (dir / "run/telemetry.csv").string() +
          " --out " + (dir / "frames").string() + " --fps 5 --size 64x48 --no-video");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("11 frames (0.00 … 2.00 s at 5 fps)"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(dir / "frames/frame_00010.png"));
  fs::remove_all(dir);
}

// With ffmpeg on the PATH the frames also become an MP4 (skipped without ffmpeg).
TEST(App, WritesAnMp4WhenFfmpegIsInstalled) {
  if (std::system("command -v ffmpeg >/dev/null 2>&1") != 0) GTEST_SKIP() << "ffmpeg not installed";
  const fs::path dir = fs::temp_directory_path() / "drivesim_visual_app_mp4";
  fs::remove_all(dir);
  fs::create_directories(dir);
  {
    std::ofstream csv(dir / "telemetry.csv");
    csv << "t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad\n";
    for (int i = 0; i <= 100; ++i) csv << i * 0.01 << "," << 0.2 * i << ",0,0.58,0,0,0\n";
  }
  const ProcResult r =
      run("--scenario " + kScenario + " --telemetry " + (dir / "telemetry.csv").string() +
          " --out " + (dir / "out").string() + " --fps 10 --size 64x48");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("video "), std::string::npos) << r.out;
  ASSERT_TRUE(fs::exists(dir / "out/run.mp4")) << r.out;
  EXPECT_GT(fs::file_size(dir / "out/run.mp4"), 500u);
  fs::remove_all(dir);
}

TEST(App, MissingTelemetryColumnIsNamed) {
  const fs::path dir = fs::temp_directory_path() / "drivesim_visual_app_test2";
  fs::create_directories(dir);
  std::ofstream(dir / "t.csv") << "t_s,x_m\n0,0\n";
  const ProcResult r = run("--scenario " + kScenario + " --telemetry " + (dir / "t.csv").string() +
                           " --out " + (dir / "o").string() + " --size 32x24 -q");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("missing column 'y_m'"), std::string::npos) << r.out;
}

}  // namespace
