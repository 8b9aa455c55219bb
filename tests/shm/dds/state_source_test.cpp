// drivesim_state_source in one process: the DDS → shm mirrors against the bridge's shm → DDS
// ones, the command-line parsers, and DdsStateSource against a writer of this test's own (UDP on
// lo with config/dds/loopback-noshm.xml, a domain per test process): the newest sample, its time
// stamp on CLOCK_MONOTONIC, and when the source counts as alive. No timing is asserted beyond
// "within the timeout" bounds that are seconds wide.

#include "drivesim/dds/state_source.hpp"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <thread>

#include "drivesim/bridge/bridge.hpp"

namespace {

using namespace drivesim;

dds::ParticipantOptions noshm() {
  dds::ParticipantOptions p;
  p.config = std::string(DRIVESIM_SOURCE_DIR) + "/config/dds/loopback-noshm.xml";
  // The test process's pid, also in its forked writer.
  static const auto domain = 100 + static_cast<std::uint32_t>(::getpid() % 120);
  p.domain = domain;
  return p;
}

TEST(StateSource, FromDdsUndoesTheBridgesToDds) {
  shm::VehicleState v{};
  v.tick = 1234;
  v.sim_time_ns = 1'234'000'000;
  v.x_m = 12.5;
  v.yaw_rad = -0.25;
  v.engine_speed_radps = 210.0;
  v.status = 0x5;
  v.gear = 3;
  const shm::VehicleState back = dds::from_dds(bridge::to_dds(v));
  EXPECT_EQ(std::memcmp(&back, &v, sizeof v), 0);
  shm::MotionState m{};
  m.pose[2] = -0.1;
  m.length_meas_m[5] = 1.75;
  m.supervisor_state = 4;
  m.present = 1;
  const shm::MotionState mback = dds::from_dds(bridge::to_dds(m));
  EXPECT_EQ(std::memcmp(&mback, &m, sizeof m), 0);
}

TEST(StateSource, ParsesTheCommandLineChoices) {
  EXPECT_EQ(dds::parse_state_source_kind("shm"), dds::StateSourceKind::kShm);
  EXPECT_EQ(dds::parse_state_source_kind("dds"), dds::StateSourceKind::kDds);
  EXPECT_FALSE(dds::parse_state_source_kind("DDS"));
  EXPECT_FALSE(dds::parse_state_source_kind(""));
  EXPECT_EQ(dds::parse_dds_domain("0"), 0u);
  EXPECT_EQ(dds::parse_dds_domain("230"), 230u);
  EXPECT_FALSE(dds::parse_dds_domain("231"));
  EXPECT_FALSE(dds::parse_dds_domain("-1"));
  EXPECT_FALSE(dds::parse_dds_domain("1x"));
  EXPECT_FALSE(dds::parse_dds_domain(""));
}

TEST(StateSource, RealtimeStampsMapOntoTheMonotonicClock) {
  const double mono = dds::monotonic_now_s();
  const double mapped = dds::realtime_to_monotonic_s(dds_time() - DDS_MSECS(250));
  EXPECT_NEAR(mono - mapped, 0.25, 0.1);  // the two reads are microseconds apart
}

TEST(StateSource, ShmSourceWithoutACoreIsAClearError) {
  try {
    dds::ShmStateSource s("nocore" + std::to_string(::getpid()), 0, false);
    FAIL() << "attached to a core that does not exist";
  } catch (const shm::SegmentError& e) {
    EXPECT_NE(std::string(e.what()).find("nocore"), std::string::npos) << e.what();
  }
}

// Waits (bounded) until `pred` holds, polling the source.
template <class F>
bool eventually(F pred, double seconds = 10) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < until) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return pred();
}

// The writer: a child process of its own (one process holds one participant per domain). It
// waits for a byte on `go` before each step (ticks 1 … 5 once the reader has matched it, tick 6,
// a RigStatus saying the core stopped), so no sleep decides what the reader sees.
[[noreturn]] void writer_child(int go) {
  try {
    dds::Participant pub(noshm());
    dds::Writer<drivesim_dds_VehicleState> w(pub);
    dds::Writer<drivesim_dds_RigStatus> ws(pub);
    if (!eventually([&] { return w.matched_readers() > 0 && ws.matched_readers() > 0; }, 30))
      std::_Exit(3);
    char c;
    if (::read(go, &c, 1) != 1) std::_Exit(4);  // the reader has matched this writer too
    shm::VehicleState v{};
    for (std::uint64_t t = 1; t <= 5; ++t) {
      v.tick = t;
      v.x_m = static_cast<double>(t);
      w.write(bridge::to_dds(v));
    }
    if (::read(go, &c, 1) != 1) std::_Exit(4);
    v.tick = 6;
    w.write(bridge::to_dds(v));
    if (::read(go, &c, 1) != 1) std::_Exit(4);
    drivesim_dds_RigStatus r{};
    r.run_state = static_cast<std::uint8_t>(shm::CoreRunState::kStopped);
    ws.write(r);
    while (::read(go, &c, 1) == 1) {
    }  // until the reader is done (EOF): the samples are delivered while the writer lives
    std::_Exit(0);
  } catch (...) {
    std::_Exit(2);
  }
}

TEST(StateSource, DdsSourceGivesTheNewestSampleAndItsLiveness) {
  noshm();  // the domain, fixed before the fork
  int fds[2];
  ASSERT_EQ(::pipe(fds), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::close(fds[1]);
    writer_child(fds[0]);
  }
  ::close(fds[0]);
  const int go = fds[1];
  auto step = [&] { ASSERT_EQ(::write(go, "x", 1), 1); };

  dds::DdsStateOptions o;
  o.participant = noshm();
  o.alive_timeout_s = 0.5;
  dds::DdsStateSource src(o);
  EXPECT_NE(src.describe().find("loopback-noshm.xml"), std::string::npos) << src.describe();
  dds::StateSample ss;
  // Before the first sample: none, and not known to be gone.
  EXPECT_EQ(src.latest(ss), shm::ReadStatus::kNeverWritten);
  EXPECT_TRUE(src.alive());
  ASSERT_TRUE(eventually([&] { return src.matched_writers() > 0; }, 30));
  step();

  ASSERT_TRUE(
      eventually([&] { return src.latest(ss) == shm::ReadStatus::kOk && ss.state.tick == 5; }, 30))
      << "newest tick " << ss.state.tick;
  EXPECT_DOUBLE_EQ(ss.state.x_m, 5.0);
  const double age = dds::monotonic_now_s() - ss.stamp_s;
  EXPECT_GE(age, -0.01);  // the write time, mapped onto this clock: not in the future
  EXPECT_LT(age, 30.0);
  EXPECT_GE(src.samples(), 1u);
  // Samples stop: no longer alive once the timeout has passed; the last sample stays readable.
  ASSERT_TRUE(eventually([&] { return !src.alive(); }));
  EXPECT_EQ(src.latest(ss), shm::ReadStatus::kOk);
  EXPECT_EQ(ss.state.tick, 5u);
  // A fresh sample: alive again.
  step();
  ASSERT_TRUE(
      eventually([&] { return src.latest(ss) == shm::ReadStatus::kOk && ss.state.tick == 6; }));
  // (alive unless this thread was held off for the whole timeout since tick 6 arrived)
  // The bridge says the core stopped: not alive at once, whatever the samples' age.
  step();
  ASSERT_TRUE(eventually([&] {
    src.alive();  // polls
    return src.run_state() == 2;
  }));
  EXPECT_FALSE(src.alive());
  ::close(go);
  int st = 0;
  ASSERT_EQ(::waitpid(child, &st, 0), child);
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << "writer child status " << st;
  std::printf("[ figures ] sample age at reading %.3f ms\n", 1e3 * age);
}

TEST(StateSource, DdsSourceWithAMissingConfigurationNamesTheFile) {
  dds::DdsStateOptions o;
  o.participant.config = "/nonexistent/drivesim-dds.xml";
  try {
    dds::DdsStateSource src(o);
    FAIL() << "made a participant from a missing file";
  } catch (const dds::DdsError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/drivesim-dds.xml"), std::string::npos)
        << e.what();
  }
}

}  // namespace
