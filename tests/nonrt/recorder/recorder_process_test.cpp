// drivesim-recorder as a process beside a live drivesim-core: every tick recorded in order (and
// beside `drivesim record`, which consumes the same ring); a recorder stopped on purpose until
// the ring laps it records the gap with its exact size; a recorder SIGKILLed mid-run leaves a
// file that reads back to within a second of the kill. No timing is asserted except that crash
// guarantee, which is the recorder's specification (figures are printed).
//
// Each recording is kept in RECORDINGS_DIR for the independent reader test (@mcap/core), which
// runs after these (ctest fixture).

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <thread>

#include "drivesim/latency/report.hpp"
#include "drivesim/nonrt/core_attach.hpp"
#include "drivesim/recorder/export.hpp"
#include "drivesim/recorder/telemetry_mcap.hpp"
#include "process.hpp"

namespace fs = std::filesystem;
namespace rec = drivesim::recorder;

namespace {

const std::string kBin = DRIVESIM_BIN_DIR;
const std::string kSrc = DRIVESIM_SOURCE_DIR;
const fs::path kKeep = RECORDINGS_DIR;
const std::string kRig = kSrc + "/config/rig.toml";

// A process started with /bin/sh -c 'exec CMD'; killed and reaped by the destructor.
class Proc {
 public:
  explicit Proc(const std::string& cmd) {
    pid_ = ::fork();
    if (pid_ == 0) {
      ::execl("/bin/sh", "sh", "-c", ("exec " + cmd).c_str(), static_cast<char*>(nullptr));
      ::_exit(127);
    }
  }
  ~Proc() {
    if (pid_ > 0 && !reaped_) {
      ::kill(pid_, SIGKILL);
      wait();
    }
  }
  Proc(const Proc&) = delete;
  Proc& operator=(const Proc&) = delete;
  pid_t pid() const { return pid_; }
  void signal(int sig) const { ::kill(pid_, sig); }
  // Exit code, or -signal; bounded by `timeout_s` (then killed: -SIGKILL).
  int wait(double timeout_s = 120) {
    if (reaped_) return code_;
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    int st = 0;
    for (;;) {
      const pid_t r = ::waitpid(pid_, &st, WNOHANG);
      if (r == pid_) break;
      if (std::chrono::steady_clock::now() > end) {
        ::kill(pid_, SIGKILL);
        ::waitpid(pid_, &st, 0);
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    reaped_ = true;
    code_ = WIFEXITED(st) ? WEXITSTATUS(st) : WIFSIGNALED(st) ? -WTERMSIG(st) : -1000;
    return code_;
  }

 private:
  pid_t pid_ = -1;
  bool reaped_ = false;
  int code_ = -1000;
};

class RecorderProcess : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/drivesim-recp-XXXXXX";
    dir_ = mkdtemp(tmpl);
    instance_ = "rec" + std::to_string(::getpid());
    fs::create_directories(kKeep);
  }
  void TearDown() override {
    fs::remove_all(dir_);
    fs::remove("/dev/shm/drivesim." + instance_ + ".core");
  }
  std::string core_cmd(double duration_s) const {
    return kBin + "/drivesim-core -q --config " + kRig + " --instance " + instance_ +
           " --duration " + std::to_string(duration_s) + " --histogram-out " +
           (dir_ / "latency.hist").string() + " > " + (dir_ / "core.log").string() + " 2>&1";
  }
  std::string recorder_cmd(const fs::path& out, const std::string& extra = "") const {
    return kBin + "/drivesim-recorder --instance " + instance_ + " --config " + kRig +
           " --participant P01 --notes 'process test' --scenario " + kSrc +
           "/config/scenarios/demo.toml --out " + out.string() + extra + " > " +
           (dir_ / "recorder.log").string() + " 2>&1";
  }
  std::uint64_t core_ticks() const {  // from the core's saved histogram: every tick it ran
    std::ifstream hf(dir_ / "latency.hist");
    return drivesim::latency::parse_cyclictest(hf, "latency.hist").ticks;
  }
  std::string logs() const {
    return drivesim::test::slurp(dir_ / "core.log") + drivesim::test::slurp(dir_ / "recorder.log");
  }
  void keep(const fs::path& file, const std::string& name, const std::string& expect) const {
    fs::copy_file(file, kKeep / (name + ".mcap"), fs::copy_options::overwrite_existing);
    std::ofstream(kKeep / (name + ".expect")) << expect << "\n";
  }
  fs::path dir_;
  std::string instance_;
};

struct Seen {
  std::uint64_t ticks = 0, first = 0, last = 0, jumps = 0, backwards = 0, gap_before_sum = 0;
};
rec::Recording read_all(const fs::path& f, Seen& s) {
  return rec::read_recording(f, [&](const rec::Recording::Tick& t) {
    const std::uint64_t k = t.sample.state.tick;
    if (s.ticks == 0)
      s.first = k;
    else if (k <= s.last)
      ++s.backwards;
    else if (k != s.last + 1)
      ++s.jumps;
    s.last = k;
    ++s.ticks;
    s.gap_before_sum += t.gap_before;
  });
}

TEST_F(RecorderProcess, EveryTickOfALiveCoreInOrderBesideTheRingsConsumer) {
  const fs::path out = dir_ / "live";
  Proc core(core_cmd(4));
  Proc recorder(recorder_cmd(out));
  // drivesim record consumes the same ring (the DDS bridge's role): the tap must not steal.
  Proc consumer(kBin + "/drivesim record -q --instance " + instance_ + " --csv " +
                (dir_ / "consumer.csv").string());
  ASSERT_EQ(core.wait(), 0) << logs();
  ASSERT_EQ(recorder.wait(), 0) << logs();
  ASSERT_EQ(consumer.wait(), 0) << logs();
  const std::uint64_t ticks = core_ticks();
  ASSERT_GT(ticks, 1000u) << logs();

  Seen s;
  const rec::Recording r = read_all(out / "recording.mcap", s);
  EXPECT_TRUE(r.complete) << r.incomplete_reason;
  EXPECT_EQ(r.error, "");
  EXPECT_EQ(s.first, 0u);
  EXPECT_EQ(s.ticks, ticks) << "every tick the core ran is in the recording";
  EXPECT_EQ(s.last + 1, ticks);
  EXPECT_EQ(s.jumps, 0u);
  EXPECT_EQ(s.backwards, 0u);
  EXPECT_TRUE(r.gap_records.empty());
  EXPECT_EQ(r.partial_ticks, 0u);
  ASSERT_GE(r.metadata.size(), 2u);
  EXPECT_EQ(r.metadata[0].metadata.at("participant"), "P01");
  EXPECT_EQ(r.metadata[0].metadata.at("notes"), "process test");
  EXPECT_EQ(r.metadata[0].metadata.at("instance"), instance_);
  EXPECT_EQ(r.metadata[1].metadata.at("ended"), "core stopped");
  // The consumer got its rows too (its own gaps counted by itself).
  std::ifstream cf(dir_ / "consumer.csv");
  std::size_t rows = 0;
  for (std::string line; std::getline(cf, line);) ++rows;
  EXPECT_GT(rows, 1000u);
  std::printf(
      "live: %llu ticks, %ju bytes (%.0f bytes/tick); consumer %zu rows\n",
      static_cast<unsigned long long>(ticks),
      static_cast<std::uintmax_t>(fs::file_size(out / "recording.mcap")),
      static_cast<double>(fs::file_size(out / "recording.mcap")) / static_cast<double>(ticks),
      rows - 1);
  keep(out / "recording.mcap", "live", "--total " + std::to_string(ticks) + " --no-gaps");
}

TEST_F(RecorderProcess, ARecorderLappedOnPurposeRecordsTheGapWithItsSize) {
  const fs::path out = dir_ / "lapped";
  Proc core(core_cmd(13));
  Proc recorder(recorder_cmd(out));
  // Let it record, then stop it for longer than the ring holds (8192 ticks at 1 kHz).
  for (int i = 0; i < 500 && !fs::exists(out / "recording.mcap"); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  std::this_thread::sleep_for(std::chrono::seconds(1));
  recorder.signal(SIGSTOP);
  std::this_thread::sleep_for(std::chrono::milliseconds(9500));
  recorder.signal(SIGCONT);
  ASSERT_EQ(core.wait(), 0) << logs();
  ASSERT_EQ(recorder.wait(), 0) << logs();
  const std::uint64_t ticks = core_ticks();

  Seen s;
  const rec::Recording r = read_all(out / "recording.mcap", s);
  EXPECT_TRUE(r.complete) << r.incomplete_reason;
  EXPECT_EQ(r.error, "");
  EXPECT_EQ(s.backwards, 0u);
  ASSERT_GE(r.gap_records.size(), 1u) << "stopped for 9.5 s, the 8.2 s ring must have lapped it";
  std::uint64_t missing = 0;
  bool lapped = false;
  for (const rec::Gap& g : r.gap_records) {
    missing += g.count;
    lapped = lapped || (g.reason == "lapped" && g.lost_reported == g.count);
  }
  EXPECT_TRUE(lapped) << "a gap with reason lapped, its size what the tap counted";
  EXPECT_EQ(s.jumps, r.gap_records.size());
  EXPECT_EQ(s.gap_before_sum, missing);
  EXPECT_EQ(s.ticks + missing, ticks) << "recorded + recorded-as-missing = every tick";
  std::printf("lapped: %llu ticks run, %llu recorded, %llu in %zu gap(s)\n",
              static_cast<unsigned long long>(ticks), static_cast<unsigned long long>(s.ticks),
              static_cast<unsigned long long>(missing), r.gap_records.size());
  keep(out / "recording.mcap", "lapped", "--total " + std::to_string(ticks) + " --lapped");
}

TEST_F(RecorderProcess, AKilledRecorderLosesAtMostTheLastSecond) {
  const fs::path out = dir_ / "killed";
  Proc core(core_cmd(8));
  Proc recorder(recorder_cmd(out));
  std::optional<drivesim::shm::Segment> seg;
  seg.emplace(drivesim::nonrt::attach_core(instance_, 10, false));
  const auto& st = seg->as<drivesim::shm::CoreSegment>().status;
  while (st.ticks.load() < 3500) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  const std::uint64_t at_kill = st.ticks.load();  // ticks run when the recorder dies
  recorder.signal(SIGKILL);
  const std::uint64_t after = st.ticks.load();
  ASSERT_EQ(recorder.wait(), -SIGKILL);
  ASSERT_EQ(core.wait(), 0) << logs();

  Seen s;
  const rec::Recording r = read_all(out / "recording.mcap", s);
  EXPECT_FALSE(r.complete);
  EXPECT_NE(r.incomplete_reason.find("not closed"), std::string::npos) << r.incomplete_reason;
  EXPECT_EQ(s.first, 0u);
  EXPECT_EQ(s.jumps, 0u);
  EXPECT_EQ(s.backwards, 0u);
  ASSERT_GT(s.ticks, 0u);
  const std::uint64_t lost = after > s.last + 1 ? after - (s.last + 1) : 0;
  std::printf(
      "killed at tick %llu..%llu; the file reads back to tick %llu: %llu ticks (%.3f s) "
      "lost; %s\n",
      static_cast<unsigned long long>(at_kill), static_cast<unsigned long long>(after),
      static_cast<unsigned long long>(s.last), static_cast<unsigned long long>(lost),
      1e-3 * static_cast<double>(lost), r.error.c_str());
  // The crash guarantee: chunks are synced every 0.5 s of recording time.
  EXPECT_LE(lost, 1000u) << "more than 1 s lost";
  ASSERT_GE(r.metadata.size(), 1u);
  EXPECT_EQ(r.metadata[0].metadata.at("participant"), "P01");

  // Export says it is truncated and how far it got, and writes what it read.
  std::vector<std::string> a = {"export", (out / "recording.mcap").string(), "--csv"};
  std::vector<char*> argv;
  for (auto& x : a) argv.push_back(x.data());
  argv.push_back(nullptr);
  testing::internal::CaptureStderr();
  const int rc = rec::export_main(3, argv.data());
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_EQ(rc, 3) << err;
  EXPECT_NE(err.find("incomplete"), std::string::npos) << err;
  EXPECT_NE(err.find(std::to_string(s.ticks) + " tick(s)"), std::string::npos) << err;
  keep(out / "recording.mcap", "killed", "--stream --no-gaps");
}

TEST_F(RecorderProcess, WithStayARestartedCoreGoesOnInTheSameFile) {
  // --stay: the core stops, a new core starts under the same instance (its restart), and the
  // recorder follows it into the same file: every tick of both runs, the change marked by a
  // drivesim.core_restart metadata record and a core_restart gap of size 0; SIGTERM ends it.
  const fs::path out = dir_ / "stay";
  Proc first(core_cmd(2));
  Proc recorder(recorder_cmd(out, " --stay"));
  ASSERT_EQ(first.wait(), 0) << logs();
  const std::uint64_t ticks1 = core_ticks();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // a pause between the two
  Proc second(core_cmd(2));
  ASSERT_EQ(second.wait(), 0) << logs();
  const std::uint64_t ticks2 = core_ticks();
  // The recorder outlives the second core too (--stay), draining its ring meanwhile.
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (drivesim::test::slurp(dir_ / "recorder.log").find("a new core") == std::string::npos &&
         std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  recorder.signal(SIGTERM);
  ASSERT_EQ(recorder.wait(), 0) << logs();

  Seen s;
  const rec::Recording r = read_all(out / "recording.mcap", s);
  EXPECT_TRUE(r.complete) << r.incomplete_reason;
  EXPECT_EQ(s.first, 0u);
  EXPECT_EQ(s.ticks, ticks1 + ticks2) << "every tick of both cores is in the recording";
  EXPECT_EQ(s.last + 1, ticks2);
  EXPECT_EQ(s.jumps, 0u);
  EXPECT_EQ(s.backwards, 1u) << "the second core's tick 0 after the first core's last tick";
  ASSERT_EQ(r.gap_records.size(), 1u);
  EXPECT_EQ(r.gap_records[0].reason, "core_restart");
  EXPECT_EQ(r.gap_records[0].first_missing_tick, 0u);
  EXPECT_EQ(r.gap_records[0].count, 0u) << "the recorder saw the new core's first tick";
  ASSERT_EQ(r.metadata.size(), 3u);
  EXPECT_EQ(r.metadata[1].name, rec::kCoreRestartMetadataName);
  EXPECT_EQ(r.metadata[1].metadata.at("core_pid"), std::to_string(second.pid()));
  EXPECT_EQ(r.metadata[1].metadata.at("after_tick"), std::to_string(ticks1 - 1));
  EXPECT_EQ(r.metadata[2].metadata.at("ended"), "signalled");
  EXPECT_EQ(r.metadata[2].metadata.at("core_restarts"), "1");
  std::printf("stay: %llu + %llu ticks of two cores in one file\n",
              static_cast<unsigned long long>(ticks1), static_cast<unsigned long long>(ticks2));
}

TEST_F(RecorderProcess, HelpAndBadUsage) {
  const auto help = drivesim::test::sh(kBin + "/drivesim-recorder --help");
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.out.find("--participant"), std::string::npos);
  const auto none = drivesim::test::sh(kBin + "/drivesim-recorder --instance x");
  EXPECT_EQ(none.status, 2);
  EXPECT_NE(none.out.find("--out DIR is required"), std::string::npos) << none.out;
  const auto bad = drivesim::test::sh(kBin + "/drivesim-recorder --out " + dir_.string() +
                                      " --scenario /nonexistent.toml");
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.out.find("/nonexistent.toml: no such file"), std::string::npos) << bad.out;
  const auto absent = drivesim::test::sh(kBin + "/drivesim-recorder --wait 0 --instance nobody" +
                                         std::to_string(::getpid()) + " --out " + dir_.string());
  EXPECT_EQ(absent.status, 1);
  EXPECT_NE(absent.out.find("no running drivesim-core"), std::string::npos) << absent.out;
}

}  // namespace
