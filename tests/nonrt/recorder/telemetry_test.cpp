// Telemetry over MCAP: samples round trip bit for bit, gaps are recorded with their size, the
// run metadata, export to CSV identical to TelemetryCsv, a batch run recorded and exported.

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "drivesim/config/rig.hpp"
#include "drivesim/core/batch.hpp"
#include "drivesim/nonrt/core_attach.hpp"
#include "drivesim/recorder/export.hpp"
#include "drivesim/recorder/offline_recording.hpp"
#include "drivesim/recorder/telemetry_mcap.hpp"
#include "drivesim/version.hpp"

namespace fs = std::filesystem;
namespace rec = drivesim::recorder;
namespace shm = drivesim::shm;

namespace {

const std::string kSrc = DRIVESIM_SOURCE_DIR;

class Telemetry : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/drivesim-rec-XXXXXX";
    dir_ = mkdtemp(tmpl);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

// Every field different, sign and magnitude varied, so a field swapped or truncated shows.
shm::TelemetrySample sample(std::uint64_t tick) {
  shm::TelemetrySample s{};
  const double k = static_cast<double>(tick);
  s.state.tick = tick;
  s.state.sim_time_ns = static_cast<std::int64_t>(tick + 1) * 1000000;
  double* d = &s.state.x_m;
  for (int i = 0; i < 27; ++i)
    d[i] = (i % 2 ? -1.0 : 1.0) * (k * 0.001 + i) / 3.0 * std::pow(10.0, i % 7 - 3);
  s.state.status = static_cast<std::uint32_t>(tick % 16);
  s.state.gear = static_cast<std::int32_t>(tick % 7) - 1;
  for (int i = 0; i < 6; ++i) {
    s.motion.pose[i] = 1e-3 * k + i;
    s.motion.length_cmd_m[i] = 1.5 + 1e-7 * k * i;
    s.motion.length_meas_m[i] = 1.5 - 1e-7 * k * i;
    s.motion.valve_cmd[i] = std::sin(k + i);
  }
  for (int i = 0; i < 3; ++i) s.motion.specific_force_mps2[i] = 9.81 / (i + 1) + k * 1e-9;
  s.motion.supervisor_state = static_cast<std::uint8_t>(tick % 6);
  s.motion.latched_fault = 3;
  s.motion.homing = 1;
  s.motion.daq_engaged = 0;
  s.motion.envelope_limited = 0x2a;
  s.motion.strut_limited = 0x15;
  s.motion.present = 1;
  s.motion.active_faults = 0x80000001u;
  s.input.seq = tick / 4 + 1;
  s.input.source_time_ns = -static_cast<std::int64_t>(tick) * 7;
  s.input.steering_wheel_angle_rad = -0.25 * std::cos(k);
  s.input.throttle = 0.5;
  s.input.brake = 1.0 / 3.0;
  s.input.clutch = 0;
  s.input.gear = shm::GearSelector::kDrive;
  s.input.flags = static_cast<std::uint32_t>(tick & 1);
  s.timing.scheduled_ns = 5'000'000'000 + static_cast<std::int64_t>(tick) * 1'000'000;
  s.timing.wake_latency_ns = 12345 + static_cast<std::int64_t>(tick % 100);
  s.timing.compute_ns = 4321;
  s.timing.overruns = tick / 1000;
  return s;
}

rec::RunInfo info_for_test() {
  rec::RunInfo info;
  info.source = "live";
  info.instance = "unit";
  info.participant = "P42";
  info.notes = "unit test \"quoted\", with\nnewline";
  info.rig_file = fs::path(kSrc) / "config/rig.toml";
  info.scenario_file = fs::path(kSrc) / "config/scenarios/demo.toml";
  info.start_unix_ns = 1'765'000'000'000'000'000;
  info.time_base_ns = 1'765'000'000'000'000'000;
  return info;
}

TEST_F(Telemetry, SamplesRoundTripBitForBit) {
  const fs::path f = dir_ / "recording.mcap";
  {
    rec::TelemetryWriter w(f, info_for_test());
    for (std::uint64_t t = 0; t < 2500; ++t) w.write(sample(t), 0);
    w.close();
    EXPECT_EQ(w.ticks(), 2500u);
    EXPECT_EQ(w.gaps(), 0u);
  }
  std::uint64_t n = 0, mismatched = 0;
  const rec::Recording r = rec::read_recording(dir_, [&](const rec::Recording::Tick& t) {
    const shm::TelemetrySample want = sample(n);
    if (std::memcmp(&want, &t.sample, sizeof want) != 0) ++mismatched;
    EXPECT_EQ(t.log_time_ns, 1'765'000'000'000'000'000ull + 5'000'000'000ull + n * 1'000'000ull);
    EXPECT_EQ(t.gap_before, 0u);
    ++n;
  });
  EXPECT_TRUE(r.complete) << r.incomplete_reason;
  EXPECT_EQ(r.error, "");
  EXPECT_EQ(n, 2500u);
  EXPECT_EQ(mismatched, 0u);
  EXPECT_EQ(r.partial_ticks, 0u);
  EXPECT_TRUE(r.gap_records.empty());
}

TEST_F(Telemetry, NonFiniteValuesSurvive) {
  const fs::path f = dir_ / "recording.mcap";
  shm::TelemetrySample s = sample(0);
  s.state.head_fy_mps2 = std::numeric_limits<double>::quiet_NaN();
  s.state.x_m = std::numeric_limits<double>::infinity();
  s.motion.pose[2] = -std::numeric_limits<double>::infinity();
  s.state.y_m = std::numeric_limits<double>::denorm_min();
  s.state.z_m = -0.0;
  {
    rec::TelemetryWriter w(f, info_for_test());
    w.write(s, 0);
    w.close();
  }
  int n = 0;
  rec::read_recording(f, [&](const rec::Recording::Tick& t) {
    EXPECT_TRUE(std::isnan(t.sample.state.head_fy_mps2));
    EXPECT_EQ(t.sample.state.x_m, std::numeric_limits<double>::infinity());
    EXPECT_EQ(t.sample.motion.pose[2], -std::numeric_limits<double>::infinity());
    EXPECT_EQ(t.sample.state.y_m, std::numeric_limits<double>::denorm_min());
    EXPECT_TRUE(std::signbit(t.sample.state.z_m));
    ++n;
  });
  EXPECT_EQ(n, 1);
}

TEST_F(Telemetry, EveryJumpInTheTickSequenceIsAGapRecordWithItsSize) {
  const fs::path f = dir_ / "recording.mcap";
  {
    rec::TelemetryWriter w(f, info_for_test());
    for (std::uint64_t t = 10; t < 100; ++t) w.write(sample(t), 0);  // began late: 0…9 missing
    for (std::uint64_t t = 150; t < 200; ++t) w.write(sample(t), t == 150 ? 50 : 0);  // lapped
    for (std::uint64_t t = 203; t < 300; ++t) w.write(sample(t), 0);  // jump, nothing reported
    w.close();
    EXPECT_EQ(w.gaps(), 3u);
    EXPECT_EQ(w.lost(), 10u + 50u + 3u);
  }
  std::vector<std::pair<std::uint64_t, std::uint64_t>> seen;  // (tick, gap_before) where > 0
  std::uint64_t ticks = 0, prev = 0;
  bool increasing = true;
  const rec::Recording r = rec::read_recording(f, [&](const rec::Recording::Tick& t) {
    if (ticks && t.sample.state.tick <= prev) increasing = false;
    prev = t.sample.state.tick;
    ++ticks;
    if (t.gap_before) seen.emplace_back(t.sample.state.tick, t.gap_before);
  });
  EXPECT_TRUE(increasing);
  EXPECT_EQ(ticks, 90u + 50u + 97u);
  ASSERT_EQ(r.gap_records.size(), 3u);
  EXPECT_EQ(r.gap_records[0].first_missing_tick, 0u);
  EXPECT_EQ(r.gap_records[0].count, 10u);
  EXPECT_EQ(r.gap_records[0].reason, "before_start");
  EXPECT_EQ(r.gap_records[1].first_missing_tick, 100u);
  EXPECT_EQ(r.gap_records[1].count, 50u);
  EXPECT_EQ(r.gap_records[1].reason, "lapped");
  EXPECT_EQ(r.gap_records[1].lost_reported, 50u);
  EXPECT_EQ(r.gap_records[2].first_missing_tick, 200u);
  EXPECT_EQ(r.gap_records[2].count, 3u);
  EXPECT_EQ(r.gap_records[2].reason, "source");
  const std::vector<std::pair<std::uint64_t, std::uint64_t>> want = {{10, 10}, {150, 50}, {203, 3}};
  EXPECT_EQ(seen, want);
}

TEST_F(Telemetry, RunMetadataNamesTheRunAndCarriesTheFiles) {
  const fs::path f = dir_ / "recording.mcap";
  {
    rec::TelemetryWriter w(f, info_for_test());
    w.write(sample(0), 0);
    w.close("core stopped");
  }
  const rec::Recording r = rec::read_recording(f, [](const rec::Recording::Tick&) {});
  ASSERT_EQ(r.metadata.size(), 2u);
  EXPECT_EQ(r.metadata[0].name, rec::kRunMetadataName);
  const auto& m = r.metadata[0].metadata;
  EXPECT_EQ(m.at("participant"), "P42");
  EXPECT_EQ(m.at("notes"), "unit test \"quoted\", with\nnewline");
  EXPECT_EQ(m.at("software_version"), drivesim::kVersion);
  EXPECT_EQ(m.at("instance"), "unit");
  EXPECT_EQ(m.at("start_time_utc"), "2025-12-06T05:46:40.000Z");
  std::ifstream sc(fs::path(kSrc) / "config/scenarios/demo.toml");
  std::stringstream ss;
  ss << sc.rdbuf();
  EXPECT_EQ(m.at("scenario_toml"), ss.str());
  EXPECT_EQ(m.at("scenario_sha256").size(), 64u);
  EXPECT_EQ(m.count("rig_sha256"), 1u);
  EXPECT_EQ(m.count("vehicle_sha256"), 1u);  // from the rig file
  EXPECT_EQ(m.count("threads_sha256"), 1u);
  EXPECT_NE(m.at("rig_file").find("config/rig.toml"), std::string::npos);
  EXPECT_EQ(r.metadata[1].name, rec::kEndMetadataName);
  EXPECT_EQ(r.metadata[1].metadata.at("ended"), "core stopped");
  EXPECT_EQ(r.metadata[1].metadata.at("ticks"), "1");
  // A missing file is refused before anything is written.
  rec::RunInfo bad = info_for_test();
  bad.scenario_file = dir_ / "nope.toml";
  try {
    rec::TelemetryWriter w(dir_ / "x.mcap", bad);
    FAIL() << "a missing scenario file was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("nope.toml: cannot read"), std::string::npos) << e.what();
  }
}

TEST_F(Telemetry, AWriterDestroyedWithoutCloseStillLeavesAClosedFile) {
  const fs::path f = dir_ / "recording.mcap";
  try {
    rec::TelemetryWriter w(f, info_for_test());
    for (std::uint64_t t = 0; t < 700; ++t) w.write(sample(t), 0);
    throw std::runtime_error("something failed mid-run");
  } catch (const std::runtime_error&) {
  }
  const rec::Recording r = rec::read_recording(f, [](const rec::Recording::Tick&) {});
  EXPECT_TRUE(r.complete) << r.incomplete_reason;
  EXPECT_EQ(r.ticks, 700u);
  ASSERT_EQ(r.metadata.size(), 2u);
  EXPECT_EQ(r.metadata[1].metadata.at("ended"),
            "not closed by the program (exception or early return)");
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

int run_export(const std::vector<std::string>& args) {
  std::vector<std::string> a = {"export"};
  a.insert(a.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& s : a) argv.push_back(s.data());
  argv.push_back(nullptr);
  return rec::export_main(static_cast<int>(a.size()), argv.data());
}

TEST_F(Telemetry, ExportWritesTheSameCsvAsTheCsvRecorder) {
  {
    rec::TelemetryWriter w(dir_ / "recording.mcap", info_for_test());
    drivesim::nonrt::TelemetryCsv csv(dir_ / "direct.csv");
    for (std::uint64_t t = 0; t < 3000; ++t) {
      if (t >= 1000 && t < 1100) continue;  // a lapped recorder
      const std::uint64_t lost = t == 1100 ? 100 : 0;
      w.write(sample(t), lost);
      csv.write(sample(t), lost);
    }
    w.close();
    csv.flush();
  }
  ASSERT_EQ(run_export({dir_.string(), "--csv"}), 0);
  const std::string got = slurp(dir_ / "telemetry.csv"), want = slurp(dir_ / "direct.csv");
  EXPECT_EQ(got.size(), want.size());
  EXPECT_TRUE(got == want) << "drivesim export differs from TelemetryCsv";
  EXPECT_NE(got.find(",1100,100,"), std::string::npos);  // tick, gap_before
  // Usage errors.
  EXPECT_EQ(run_export({dir_.string()}), 2);  // no format
  EXPECT_EQ(run_export({"--csv"}), 2);        // no path
  EXPECT_EQ(run_export({(dir_ / "nothing").string(), "--csv"}), 1);
}

TEST_F(Telemetry, ExportOfATruncatedRecordingSaysHowFarItGot) {
  const fs::path f = dir_ / "recording.mcap";
  {
    rec::TelemetryWriter w(f, info_for_test());
    for (std::uint64_t t = 0; t < 3000; ++t) w.write(sample(t), 0);
    w.close();
  }
  const std::string bytes = slurp(f);
  const fs::path cut_dir = dir_ / "cut";
  fs::create_directories(cut_dir);
  std::ofstream(cut_dir / "recording.mcap", std::ios::binary)
      .write(bytes.data(), static_cast<std::streamsize>(bytes.size() * 2 / 3));
  testing::internal::CaptureStderr();
  const int rc = run_export({cut_dir.string(), "--csv"});
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_EQ(rc, 3) << err;
  EXPECT_NE(err.find("incomplete (no trailing magic"), std::string::npos) << err;
  EXPECT_NE(err.find("damaged: " + (cut_dir / "recording.mcap").string() + ":"), std::string::npos)
      << err;
  EXPECT_NE(err.find(": truncated "), std::string::npos) << err;  // chunk or its index
  EXPECT_NE(err.find("up to byte"), std::string::npos) << err;
  // What it wrote is every whole chunk: 0.5 s each, so a multiple of 500 ticks, in order.
  const std::string csv = slurp(cut_dir / "telemetry.csv");
  std::size_t rows = 0;
  for (char c : csv) rows += c == '\n';
  rows -= 1;
  EXPECT_GT(rows, 0u);
  EXPECT_EQ(rows % 500, 0u) << rows;
}

// A batch run (drivesim offline's pipeline) recorded through open_offline_recording, exported,
// and compared with the CSV the same run writes directly.
TEST_F(Telemetry, ABatchRunRecordedAndExportedMatchesItsCsv) {
  namespace core = drivesim::core;
  const fs::path rig_path = fs::path(kSrc) / "config/rig.toml";
  const auto rig = drivesim::config::load_rig(rig_path);
  const auto scenario =
      drivesim::driver::load_scenario(fs::path(kSrc) / "config/scenarios/demo.toml");
  core::CoreModel model = core::build_core_model(rig, &scenario);
  model.motion_start_parked = true;
  auto seg = std::make_unique<shm::CoreSegment>();
  core::init_core_segment(*seg, model.period_ns);
  core::CorePipeline pipe(model, *seg);
  rec::RunInfo info = rec::offline_run_info(rig_path, scenario.file);
  info.participant = "batch";
  auto mc = rec::open_offline_recording(dir_, info);
  drivesim::nonrt::TelemetryCsv csv(dir_ / "direct.csv");
  std::atomic<bool> stop{false};
  const core::BatchResult br = core::run_batch(
      pipe, *seg, scenario, 3.0, stop, [&](const shm::TelemetrySample& s, std::uint64_t gap) {
        mc->write(s, gap);
        csv.write(s, gap);
      });
  mc->close("completed");
  csv.flush();
  EXPECT_EQ(mc->ticks(), br.ticks);
  ASSERT_EQ(run_export({dir_.string(), "--csv", "-q"}), 0);
  EXPECT_TRUE(slurp(dir_ / "telemetry.csv") == slurp(dir_ / "direct.csv"));
  const rec::Recording r = rec::read_recording(dir_, [](const rec::Recording::Tick&) {});
  EXPECT_EQ(r.ticks, br.ticks);
  EXPECT_EQ(r.metadata.at(0).metadata.at("source"), "offline");
  std::printf("batch run: %llu ticks, %ju bytes of MCAP, %ju bytes of CSV\n",
              static_cast<unsigned long long>(br.ticks),
              static_cast<std::uintmax_t>(fs::file_size(dir_ / "recording.mcap")),
              static_cast<std::uintmax_t>(fs::file_size(dir_ / "direct.csv")));
}

}  // namespace
