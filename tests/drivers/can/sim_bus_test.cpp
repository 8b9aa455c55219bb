// The simulated CAN bus (drivers/can/src/sim_bus.cpp): frames, filters, loss and delay injection,
// bus-off, a closed peer, malformed datagrams, and two processes. Timeouts are generous and only
// guard against hangs.
#include "drivesim/can/sim_bus.hpp"

#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "alloc_counter.hpp"
#include "drivesim/protocol/daq.hpp"

namespace drivesim::can {
namespace {

constexpr std::int64_t kGuardNs = 5'000'000'000;  // 5 s: only against a hang

Frame make(std::uint16_t id, std::uint8_t dlc, std::uint8_t first = 0) {
  Frame f;
  f.id = id;
  f.dlc = dlc;
  for (std::uint8_t i = 0; i < dlc; ++i) f.data[i] = static_cast<std::uint8_t>(first + i);
  return f;
}

TEST(SimBus, CarriesFramesBothWaysInOrder) {
  std::string err;
  auto [a, b] = SimBus::pair({}, {}, &err);
  ASSERT_TRUE(a && b) << err;
  for (std::uint8_t i = 0; i <= 8; ++i) ASSERT_EQ(a->send(make(0x100 + i, i, i)), IoStatus::kOk);
  ASSERT_EQ(b->send(make(0x7FF, 8, 0xF0)), IoStatus::kOk);
  for (std::uint8_t i = 0; i <= 8; ++i) {
    Frame f;
    ASSERT_EQ(b->receive(f, kGuardNs), IoStatus::kOk);
    EXPECT_TRUE(same_payload(f, make(0x100 + i, i, i))) << "frame " << int(i);
    EXPECT_GT(f.timestamp_ns, 0);
  }
  Frame f;
  ASSERT_EQ(a->receive(f, kGuardNs), IoStatus::kOk);
  EXPECT_TRUE(same_payload(f, make(0x7FF, 8, 0xF0)));
  EXPECT_EQ(a->receive(f, 0), IoStatus::kTimeout);
  EXPECT_EQ(a->status().tx_frames, 9u);
  EXPECT_EQ(b->status().rx_frames, 9u);
}

TEST(SimBus, RefusesInvalidFrames) {
  auto [a, b] = SimBus::pair();
  EXPECT_EQ(a->send(make(0x800, 1)), IoStatus::kInvalid);
  Frame f = make(0x10, 1);
  f.dlc = 9;
  EXPECT_EQ(a->send(f), IoStatus::kInvalid);
}

TEST(SimBus, FiltersLikeCanRawFilter) {
  auto [a, b] = SimBus::pair();
  const Filter only_valves[] = {{0x110, 0x7FE}};  // 0x110 and 0x111
  ASSERT_TRUE(b->set_filters(only_valves));
  for (const std::uint16_t id :
       std::initializer_list<std::uint16_t>{0x100, 0x110, 0x111, 0x112, 0x180})
    ASSERT_EQ(a->send(make(id, 2)), IoStatus::kOk);
  Frame f;
  ASSERT_EQ(b->receive(f, kGuardNs), IoStatus::kOk);
  EXPECT_EQ(f.id, 0x110);
  ASSERT_EQ(b->receive(f, kGuardNs), IoStatus::kOk);
  EXPECT_EQ(f.id, 0x111);
  EXPECT_EQ(b->receive(f, 0), IoStatus::kTimeout);
  EXPECT_EQ(b->status().rx_filtered, 3u);
  // An empty list accepts nothing.
  ASSERT_TRUE(b->set_filters({}));
  ASSERT_EQ(a->send(make(0x110, 2)), IoStatus::kOk);
  EXPECT_EQ(b->receive(f, 0), IoStatus::kTimeout);
  std::array<Filter, 17> too_many{};
  EXPECT_FALSE(b->set_filters(too_many));
}

TEST(SimBus, DropsEveryNthFrame) {
  SimBusOptions lossy;
  lossy.drop_every_n = 4;
  auto [a, b] = SimBus::pair(lossy, {});
  int dropped = 0;
  for (int i = 0; i < 40; ++i)
    if (a->send(make(0x180, 1, static_cast<std::uint8_t>(i))) == IoStatus::kDropped) ++dropped;
  EXPECT_EQ(dropped, 10);
  int got = 0;
  Frame f;
  while (b->receive(f, 0) == IoStatus::kOk) {
    EXPECT_NE((f.data[0] + 1) % 4, 0) << "frame " << int(f.data[0]) << " should have been lost";
    ++got;
  }
  EXPECT_EQ(got, 30);
  EXPECT_EQ(a->status().tx_dropped, 10u);
}

TEST(SimBus, RandomLossIsRepeatableForASeed) {
  auto run = [](std::uint64_t seed) {
    SimBusOptions o;
    o.loss_probability = 0.3;
    o.seed = seed;
    auto [a, b] = SimBus::pair(o, {});
    std::vector<int> lost;
    for (int i = 0; i < 200; ++i)
      if (a->send(make(0x180, 0)) == IoStatus::kDropped) lost.push_back(i);
    return lost;
  };
  const auto l1 = run(42);
  EXPECT_EQ(l1, run(42));
  EXPECT_NE(l1, run(43));
  EXPECT_GT(l1.size(), 30u);  // 30 % of 200 = 60 expected; far from 0 and 200
  EXPECT_LT(l1.size(), 100u);
}

TEST(SimBus, DelayHoldsFramesBack) {
  SimBusOptions slow;
  slow.delay_ns = 60'000'000'000;  // a minute: certainly not delivered by the next call
  auto [a, b] = SimBus::pair({}, slow);
  ASSERT_EQ(a->send(make(0x190, 8)), IoStatus::kOk);
  Frame f;
  EXPECT_EQ(b->receive(f, 0), IoStatus::kTimeout);
  b->set_options({});  // delay off: the held frame is due now
  ASSERT_EQ(b->receive(f, kGuardNs), IoStatus::kOk);
  EXPECT_EQ(f.id, 0x190);
}

TEST(SimBus, BusOffRefusesSendingUntilRestarted) {
  auto [a, b] = SimBus::pair();
  a->inject_bus_off(true);
  EXPECT_EQ(a->send(make(0x110, 8)), IoStatus::kBusOff);
  EXPECT_EQ(a->status().state, BusState::kBusOff);
  EXPECT_EQ(a->status().bus_off_events, 1u);
  a->inject_bus_off(false);
  EXPECT_EQ(a->status().state, BusState::kErrorActive);
  EXPECT_EQ(a->status().restarts, 1u);
  EXPECT_EQ(a->send(make(0x110, 8)), IoStatus::kOk);
  EXPECT_STREQ(to_string(BusState::kBusOff), "bus-off");
}

TEST(SimBus, ClosedPeerIsSeen) {
  auto [a, b] = SimBus::pair();
  ASSERT_EQ(a->send(make(0x1A0, 8)), IoStatus::kOk);
  a->close();
  Frame f;
  ASSERT_EQ(b->receive(f, kGuardNs), IoStatus::kOk);  // what was sent still arrives
  EXPECT_EQ(b->receive(f, kGuardNs), IoStatus::kClosed);
  EXPECT_EQ(a->send(make(0x1A0, 8)), IoStatus::kClosed);
  EXPECT_NE(b->send(make(0x1A0, 8)), IoStatus::kOk);
}

TEST(SimBus, MalformedDatagramsAreCountedNotDelivered) {
  auto [a, b] = SimBus::pair();
  const std::uint8_t junk[5] = {1, 2, 3, 4, 5};
  ASSERT_EQ(::send(a->fd(), junk, sizeof junk, 0), 5);
  std::uint8_t wrong_magic[kSimDatagramBytes] = {};
  ASSERT_EQ(::send(a->fd(), wrong_magic, sizeof wrong_magic, 0),
            static_cast<ssize_t>(sizeof wrong_magic));
  ASSERT_EQ(a->send(make(0x080, 4)), IoStatus::kOk);
  Frame f;
  ASSERT_EQ(b->receive(f, kGuardNs), IoStatus::kOk);
  EXPECT_EQ(f.id, 0x080);
  EXPECT_EQ(b->status().rx_invalid, 2u);
}

TEST(SimBus, SendAndReceiveDoNotAllocate) {
  auto [a, b] = SimBus::pair();
  int got = 0;
  test::alloc_counting(true);
  for (int i = 0; i < 200; ++i) {
    Frame f = make(0x110, 8, static_cast<std::uint8_t>(i));
    if (a->send(f) == IoStatus::kOk && b->receive(f, kGuardNs) == IoStatus::kOk) ++got;
  }
  test::alloc_counting(false);
  EXPECT_EQ(test::alloc_count(), 0u);
  EXPECT_EQ(got, 200);
}

// The DAQ protocol over the bus: one cycle of commands out, feedback back.
TEST(SimBus, CarriesADaqCycle) {
  namespace daq = protocol::daq;
  auto [host, rig] = SimBus::pair();
  std::array<Frame, 2> cmd;
  ASSERT_EQ(daq::encode_valve_commands({0.1, -0.2, 0.3, -0.4, 0.5, -0.6}, 17, true, cmd),
            daq::DaqError::kNone);
  for (const Frame& f : cmd) ASSERT_EQ(host->send(f), IoStatus::kOk);
  daq::CounterTracker t0, t1;
  daq::ValveCommandFrame v;
  Frame f;
  ASSERT_EQ(rig->receive(f, kGuardNs), IoStatus::kOk);
  ASSERT_EQ(daq::decode(f, v, t0), daq::DaqError::kNone);
  EXPECT_NEAR(v.command[1], -0.2, 1e-4);
  ASSERT_EQ(rig->receive(f, kGuardNs), IoStatus::kOk);
  ASSERT_EQ(daq::decode(f, v, t1), daq::DaqError::kNone);
  EXPECT_NEAR(v.command[2], -0.6, 1e-4);
  daq::PositionFrame p;
  p.length_m = {1.78, 1.79, 1.80};
  p.counter = 5;
  ASSERT_EQ(daq::encode(p, f), daq::DaqError::kNone);
  ASSERT_EQ(rig->send(f), IoStatus::kOk);
  ASSERT_EQ(host->receive(f, kGuardNs), IoStatus::kOk);
  daq::PositionFrame q;
  ASSERT_EQ(daq::decode(f, q), daq::DaqError::kNone);
  EXPECT_NEAR(q.length_m[2], 1.80, 2e-5);
}

// Two processes over a socket pair (fork): the child echoes each frame with id + 1.
TEST(SimBus, BetweenTwoProcessesOverAPair) {
  auto [a, b] = SimBus::pair();
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    a.reset();
    for (int i = 0; i < 100; ++i) {
      Frame f;
      if (b->receive(f, kGuardNs) != IoStatus::kOk) ::_exit(1);
      f.id = static_cast<std::uint16_t>(f.id + 1);
      if (b->send(f) != IoStatus::kOk) ::_exit(2);
    }
    ::_exit(0);
  }
  b.reset();
  for (int i = 0; i < 100; ++i) {
    ASSERT_EQ(a->send(make(0x200, 8, static_cast<std::uint8_t>(i))), IoStatus::kOk);
    Frame f;
    ASSERT_EQ(a->receive(f, kGuardNs), IoStatus::kOk) << "echo " << i;
    EXPECT_EQ(f.id, 0x201);
    EXPECT_EQ(f.data[0], i);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
}

// Two unrelated endpoints at socket paths (as drivesim-daq and drivesim-rig-sim would be).
TEST(SimBus, BetweenTwoProcessesAtSocketPaths) {
  const auto dir = std::filesystem::temp_directory_path() / ("dscan." + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string host_path = (dir / "host").string(), rig_path = (dir / "rig").string();
  std::string err;
  auto host = SimBus::bind(host_path, rig_path, {}, &err);
  ASSERT_TRUE(host) << err;
  // Nobody at the rig's path yet: the frame is not acknowledged.
  EXPECT_EQ(host->send(make(0x110, 8)), IoStatus::kDropped);
  EXPECT_EQ(host->status().ack_errors, 1u);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    host.reset();  // closes the child's copy; the path stays (only the binder unlinks it)
    auto rig = SimBus::bind(rig_path, host_path);
    if (!rig) ::_exit(1);
    if (rig->send(make(0x1A0, 8, 0xAA)) != IoStatus::kOk) ::_exit(2);  // "I am here"
    for (int i = 0; i < 50; ++i) {
      Frame f;
      if (rig->receive(f, kGuardNs) != IoStatus::kOk) ::_exit(3);
      f.id = protocol::daq::kPositionId0;
      if (rig->send(f) != IoStatus::kOk) ::_exit(4);
    }
    ::_exit(0);
  }
  Frame f;
  ASSERT_EQ(host->receive(f, kGuardNs), IoStatus::kOk);
  EXPECT_EQ(f.id, 0x1A0);
  for (int i = 0; i < 50; ++i) {
    ASSERT_EQ(host->send(make(0x110, 8, static_cast<std::uint8_t>(i))), IoStatus::kOk);
    ASSERT_EQ(host->receive(f, kGuardNs), IoStatus::kOk);
    EXPECT_EQ(f.id, protocol::daq::kPositionId0);
    EXPECT_EQ(f.data[0], i);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  host.reset();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace drivesim::can
