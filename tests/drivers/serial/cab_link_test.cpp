// The cab link's transport between a host (termios port) and a simulated cab (pty master),
// both driven through CabLink as drivesim-cab and drivesim-cab-emu will drive it
// (drivers/serial/src/cab_link.cpp, pty_master.cpp). Time for the reconnect pacing is injected;
// I/O timeouts are generous and only guard against hangs.
#include "drivesim/serial/cab_link.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <vector>

#include "drivesim/serial/pty_master.hpp"
#include "drivesim/serial/termios_port.hpp"

namespace drivesim::serial {
namespace {

using protocol::CabFrame;
constexpr std::int64_t kSecond = 1'000'000'000;
constexpr std::int64_t kGuardNs = 5 * kSecond;

protocol::CabInputs inputs(int i) {
  protocol::CabInputs m{};
  m.steering_counts = i;
  m.gear = protocol::kCabGearNeutral;
  return m;
}

// Services `link` until `want` frames arrived or `tries` service calls passed.
std::vector<CabFrame> pump(CabLink& link, std::int64_t& now, std::size_t want, int tries = 200,
                           std::vector<LinkEvent>* events = nullptr) {
  std::vector<CabFrame> got;
  for (int i = 0; i < tries && got.size() < want; ++i) {
    now += kSecond;
    const LinkEvent e = link.service(now, 20'000'000, [&](const CabFrame& f) { got.push_back(f); });
    if (events && e != LinkEvent::kNone) events->push_back(e);
  }
  return got;
}

class CabLinkTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("dscablink." + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
    link_path_ = dir_ / "cab";
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  void point_link_to(const std::filesystem::path& target) {
    const auto tmp = dir_ / "cab.new";
    std::filesystem::remove(tmp);
    std::filesystem::create_symlink(target, tmp);
    std::filesystem::rename(tmp, link_path_);
  }
  std::unique_ptr<CabLink> make_cab() {
    auto pty = std::make_unique<PtyMaster>();
    std::string err;
    EXPECT_TRUE(pty->create(&err)) << err;
    point_link_to(pty->slave_path());
    const PortSettings s = pty->settings();
    auto link = std::make_unique<CabLink>(std::move(pty), s);
    EXPECT_TRUE(link->open(0, &err)) << err;
    return link;
  }
  std::unique_ptr<CabLink> make_host() {
    return std::make_unique<CabLink>(std::make_unique<TermiosPort>(),
                                     PortSettings{link_path_.string(), 921600});
  }
  std::filesystem::path dir_, link_path_;
};

TEST_F(CabLinkTest, BothWays) {
  auto cab = make_cab();
  auto host = make_host();
  std::string err;
  std::int64_t now = 0;
  ASSERT_TRUE(host->open(now, &err)) << err;
  for (int i = 0; i < 50; ++i) ASSERT_EQ(cab->send(inputs(i), kGuardNs), IoStatus::kOk);
  const auto got = pump(*host, now, 50);
  ASSERT_EQ(got.size(), 50u);
  EXPECT_EQ(std::get<protocol::CabInputs>(got[49].message).steering_counts, 49);
  protocol::TorqueCommand t{};
  t.enable = 1;
  t.echo_seq = got[49].seq;
  ASSERT_EQ(host->send(t, kGuardNs), IoStatus::kOk);
  std::int64_t cab_now = 0;
  const auto back = pump(*cab, cab_now, 1);
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(std::get<protocol::TorqueCommand>(back[0].message).echo_seq, 49);
  EXPECT_EQ(host->stats().tx_frames, 1u);
  EXPECT_EQ(cab->stats().tx_frames, 50u);
  // A message the encoder refuses is counted, not sent.
  protocol::TorqueCommand bad{};
  bad.enable = 7;
  EXPECT_EQ(host->send(bad, kGuardNs), IoStatus::kError);
  EXPECT_EQ(host->stats().tx_refused, 1u);
}

// The host process restarts: the simulated cab must not see a hang-up (it holds its own slave
// descriptor), and the new host picks the stream up.
TEST_F(CabLinkTest, HostRestartsWhileTheCabStaysUp) {
  auto cab = make_cab();
  std::int64_t now = 0;
  {
    auto host = make_host();
    ASSERT_TRUE(host->open(now));
    ASSERT_EQ(cab->send(inputs(1), kGuardNs), IoStatus::kOk);
    ASSERT_EQ(pump(*host, now, 1).size(), 1u);
  }  // host gone
  std::int64_t cab_now = 0;
  std::vector<LinkEvent> cab_events;
  EXPECT_EQ(pump(*cab, cab_now, 1, 3, &cab_events).size(), 0u);
  EXPECT_TRUE(cab_events.empty());  // no hang-up, no error on the cab's side
  EXPECT_TRUE(cab->connected());
  EXPECT_EQ(cab->send(inputs(2), kGuardNs), IoStatus::kOk);  // nobody listening: buffered
  auto host = make_host();
  ASSERT_TRUE(host->open(now));  // flushes what the cab sent meanwhile
  ASSERT_EQ(cab->send(inputs(3), kGuardNs), IoStatus::kOk);
  const auto got = pump(*host, now, 1);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(std::get<protocol::CabInputs>(got[0].message).steering_counts, 3);
}

// The cab goes away (cable pulled), the link path disappears, then a cab is back behind it.
TEST_F(CabLinkTest, CabUnpluggedAndPluggedBack) {
  auto cab = make_cab();
  auto host = make_host();
  std::int64_t now = 0;
  ASSERT_TRUE(host->open(now));
  ASSERT_EQ(cab->send(inputs(0), kGuardNs), IoStatus::kOk);
  ASSERT_EQ(pump(*host, now, 1).size(), 1u);

  cab.reset();
  point_link_to(dir_ / "gone");
  std::vector<LinkEvent> events;
  pump(*host, now, 1, 4, &events);
  ASSERT_GE(events.size(), 2u);
  EXPECT_EQ(events[0], LinkEvent::kDisconnected);
  EXPECT_EQ(events[1], LinkEvent::kReconnectFailed);
  EXPECT_FALSE(host->connected());
  EXPECT_NE(host->last_error().find(link_path_.string()), std::string::npos) << host->last_error();
  EXPECT_EQ(host->send(protocol::HostControl{}, kGuardNs), IoStatus::kDisconnected);

  cab = make_cab();  // plugged back: a new pty behind the same link path
  events.clear();
  for (int i = 0; i < 5; ++i) ASSERT_EQ(cab->send(inputs(100 + i), kGuardNs), IoStatus::kOk);
  // The host reconnects when the policy says so (injected time moves 1 s per service call), and
  // the frames the cab sent before that are flushed: send fresh ones once it is back.
  for (int i = 0; i < 20 && !host->connected(); ++i) pump(*host, now, 1, 1, &events);
  ASSERT_TRUE(host->connected()) << host->last_error();
  EXPECT_EQ(events.back(), LinkEvent::kConnected);
  for (int i = 0; i < 5; ++i) ASSERT_EQ(cab->send(inputs(200 + i), kGuardNs), IoStatus::kOk);
  const auto got = pump(*host, now, 5);
  ASSERT_EQ(got.size(), 5u);
  EXPECT_EQ(std::get<protocol::CabInputs>(got[0].message).steering_counts, 200);
  EXPECT_EQ(host->rx_counters().sequence_gaps, 0u);  // reset_stream on reconnect
  EXPECT_EQ(host->stats().connects, 2u);
  EXPECT_EQ(host->stats().disconnects, 1u);
  EXPECT_GE(host->stats().reconnect_failures, 1u);
  EXPECT_STREQ(to_string(LinkEvent::kReconnectFailed), "reconnect failed");
}

TEST(PtyMaster, CannotBeReopened) {
  PtyMaster p;
  std::string err;
  ASSERT_TRUE(p.create(&err)) << err;
  EXPECT_EQ(p.slave_path().rfind("/dev/pts/", 0), 0u) << p.slave_path();
  EXPECT_FALSE(p.reopen(&err));
  EXPECT_NE(err.find("cannot be reopened"), std::string::npos) << err;
  std::uint8_t b[4];
  EXPECT_EQ(p.read(b, 0).status, IoStatus::kClosed);  // reopen closed it
}

}  // namespace
}  // namespace drivesim::serial
