// The SocketCAN backend (drivers/can/src/socketcan.cpp) against a real kernel's CAN stack: what
// needs PF_CAN, CAN_RAW and vcan and so runs inside the qemu guest (run_guest_test.sh), linked
// -static with socketcan_test.cpp. Two sockets talking on vcan0, the kernel's filters, receive
// timestamps, error frames as far as vcan carries them (injected by a third raw socket: vcan has
// no controller of its own), receive-queue overflow (SO_RXQ_OVFL), the link going down, coming
// back and going away. Where the kernel has no CAN (an ordinary host) every case skips with the
// reason.
// glibc's <net/if.h> before the kernel's headers (which then leave struct ifreq to it).
#include <net/if.h>
// clang-format off
#include <gtest/gtest.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <linux/if_link.h>
#include <linux/netlink.h>
#include <linux/rtnetlink.h>
// clang-format on
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "drivesim/can/socketcan.hpp"
#include "drivesim/protocol/daq.hpp"

namespace drivesim::can {
namespace {

// ---- Link set-up over rtnetlink and ioctl (busybox's ip need not know `type vcan`) -------------

std::string err_text(int e) {
  return std::string(std::strerror(e)) + " (errno " + std::to_string(e) + ")";
}

// Sends one rtnetlink request and reads its ACK; "" on success, else what failed.
std::string rtnl_request(nlmsghdr* req) {
  const int fd = ::socket(AF_NETLINK, SOCK_RAW | SOCK_CLOEXEC, NETLINK_ROUTE);
  if (fd < 0) return "socket(AF_NETLINK) failed: " + err_text(errno);
  sockaddr_nl kernel{};
  kernel.nl_family = AF_NETLINK;
  std::string why;
  if (::sendto(fd, req, req->nlmsg_len, 0, reinterpret_cast<sockaddr*>(&kernel), sizeof kernel) <
      0) {
    why = "rtnetlink send failed: " + err_text(errno);
  } else {
    alignas(nlmsghdr) char buf[4096];
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    const auto* h = reinterpret_cast<const nlmsghdr*>(buf);
    if (n < 0)
      why = "rtnetlink recv failed: " + err_text(errno);
    else if (!NLMSG_OK(h, static_cast<unsigned>(n)) || h->nlmsg_type != NLMSG_ERROR)
      why = "rtnetlink: no ACK";
    else if (const int e = -static_cast<const nlmsgerr*>(NLMSG_DATA(h))->error; e != 0)
      why = "rtnetlink: " + err_text(e);
  }
  ::close(fd);
  return why;
}

struct LinkRequest {
  nlmsghdr nh;
  ifinfomsg ifi;
  alignas(NLMSG_ALIGNTO) char attrs[256];
};

rtattr* add_attr(LinkRequest& r, unsigned short type, const void* data, std::size_t len) {
  auto* a = reinterpret_cast<rtattr*>(reinterpret_cast<char*>(&r) + NLMSG_ALIGN(r.nh.nlmsg_len));
  a->rta_type = type;
  a->rta_len = static_cast<unsigned short>(RTA_LENGTH(len));
  if (len) std::memcpy(RTA_DATA(a), data, len);
  r.nh.nlmsg_len = static_cast<std::uint32_t>(NLMSG_ALIGN(r.nh.nlmsg_len) + RTA_ALIGN(a->rta_len));
  return a;
}

LinkRequest link_request(std::uint16_t type, std::uint16_t flags) {
  LinkRequest r{};
  r.nh.nlmsg_len = NLMSG_LENGTH(sizeof(ifinfomsg));
  r.nh.nlmsg_type = type;
  r.nh.nlmsg_flags = static_cast<std::uint16_t>(NLM_F_REQUEST | NLM_F_ACK | flags);
  r.ifi.ifi_family = AF_UNSPEC;
  return r;
}

// `ip link add dev NAME type vcan`.
std::string create_vcan(const std::string& name) {
  LinkRequest r = link_request(RTM_NEWLINK, NLM_F_CREATE | NLM_F_EXCL);
  add_attr(r, IFLA_IFNAME, name.c_str(), name.size() + 1);
  rtattr* info = add_attr(r, IFLA_LINKINFO, nullptr, 0);
  add_attr(r, IFLA_INFO_KIND, "vcan", 4);
  info->rta_len = static_cast<unsigned short>(reinterpret_cast<char*>(&r) + r.nh.nlmsg_len -
                                              reinterpret_cast<char*>(info));
  return rtnl_request(&r.nh);
}

// `ip link del dev NAME`.
std::string delete_link(const std::string& name) {
  LinkRequest r = link_request(RTM_DELLINK, 0);
  add_attr(r, IFLA_IFNAME, name.c_str(), name.size() + 1);
  return rtnl_request(&r.nh);
}

// `ip link set NAME up|down`.
std::string set_link_up(const std::string& name, bool up) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return "socket(AF_INET) failed: " + err_text(errno);
  ifreq ifr{};
  std::snprintf(ifr.ifr_name, IFNAMSIZ, "%s", name.c_str());
  std::string why;
  if (::ioctl(fd, SIOCGIFFLAGS, &ifr) < 0) {
    why = "SIOCGIFFLAGS " + name + ": " + err_text(errno);
  } else {
    ifr.ifr_flags = static_cast<short>(up ? (ifr.ifr_flags | IFF_UP) : (ifr.ifr_flags & ~IFF_UP));
    if (::ioctl(fd, SIOCSIFFLAGS, &ifr) < 0) why = "SIOCSIFFLAGS " + name + ": " + err_text(errno);
  }
  ::close(fd);
  return why;
}

// `ip link set NAME mtu N` (vcan takes 16, CAN_MTU, or 72, CANFD_MTU, while it is down).
std::string set_mtu(const std::string& name, int mtu) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return "socket(AF_INET) failed: " + err_text(errno);
  ifreq ifr{};
  std::snprintf(ifr.ifr_name, IFNAMSIZ, "%s", name.c_str());
  ifr.ifr_mtu = mtu;
  std::string why;
  if (::ioctl(fd, SIOCSIFMTU, &ifr) < 0) why = "SIOCSIFMTU " + name + ": " + err_text(errno);
  ::close(fd);
  return why;
}

// vcan0, created and brought up before any test runs (the shared socketcan_test.cpp finds it).
class Vcan0 : public ::testing::Environment {
 public:
  void SetUp() override {
    std::string why;
    if (!socketcan_available(&why)) return;
    if (::if_nametoindex("vcan0") == 0) {
      const std::string e = create_vcan("vcan0");
      if (!e.empty())
        std::printf("note: could not create vcan0: %s\n", e.c_str());
      else
        std::printf("vcan0 created over rtnetlink\n");
    }
    const std::string e = set_link_up("vcan0", true);
    if (!e.empty()) std::printf("note: could not bring vcan0 up: %s\n", e.c_str());
  }
};
const auto* const kVcan0 = ::testing::AddGlobalTestEnvironment(new Vcan0);

// Skips the test (with the reason) unless vcan0 is there and up.
// Puts a link back up (or removes a made one) however the test ends, so that a failed case
// does not take the later ones down with it.
struct LinkUpAtExit {
  std::string name;
  ~LinkUpAtExit() { set_link_up(name, true); }
};
struct LinkDeletedAtExit {
  std::string name;
  ~LinkDeletedAtExit() {
    if (::if_nametoindex(name.c_str()) != 0) delete_link(name);
  }
};

#define REQUIRE_VCAN0()                                                                    \
  do {                                                                                     \
    std::string why_;                                                                      \
    if (!socketcan_available(&why_)) GTEST_SKIP() << "no SocketCAN here: " << why_;        \
    if (::if_nametoindex("vcan0") == 0) GTEST_SKIP() << "no vcan0 (vcan module missing?)"; \
  } while (0)

std::int64_t realtime_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

Frame frame(std::uint16_t id, std::initializer_list<std::uint8_t> bytes) {
  Frame f;
  f.id = id;
  f.dlc = static_cast<std::uint8_t>(bytes.size());
  std::size_t i = 0;
  for (std::uint8_t b : bytes) f.data[i++] = b;
  return f;
}

std::unique_ptr<SocketCanBus> open_or_fail(const std::string& ifname) {
  std::string err;
  auto bus = SocketCanBus::open(ifname, &err);
  EXPECT_TRUE(bus) << err;
  return bus;
}

// A plain CAN_RAW socket bound to `ifname`, for what the backend never sends: error frames (as a
// controller would report them), extended and remote frames.
class RawSocket {
 public:
  explicit RawSocket(const std::string& ifname) {
    fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = static_cast<int>(::if_nametoindex(ifname.c_str()));
    if (fd_ >= 0 && ::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0) {
      ::close(fd_);
      fd_ = -1;
    }
  }
  ~RawSocket() {
    if (fd_ >= 0) ::close(fd_);
  }
  RawSocket(const RawSocket&) = delete;
  RawSocket& operator=(const RawSocket&) = delete;
  bool ok() const { return fd_ >= 0; }
  // Writes one classic frame; "" on success.
  std::string write(canid_t id, std::initializer_list<std::uint8_t> bytes) {
    can_frame cf{};
    cf.can_id = id;
    cf.len = static_cast<std::uint8_t>(bytes.size());
    std::size_t i = 0;
    for (std::uint8_t b : bytes) cf.data[i++] = b;
    if (::write(fd_, &cf, sizeof cf) != static_cast<ssize_t>(sizeof cf)) return err_text(errno);
    return {};
  }
  // An error frame as a controller driver reports it (CAN_ERR_DLC = 8 data bytes).
  std::string error_frame(canid_t classes, std::array<std::uint8_t, 8> d) {
    return write(CAN_ERR_FLAG | classes, {d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7]});
  }

 private:
  int fd_ = -1;
};

// Reads until nothing more comes within 200 ms; the number of data frames returned.
int drain(SocketCanBus& bus, std::vector<Frame>* got = nullptr) {
  int n = 0;
  Frame f;
  while (bus.receive(f, 200'000'000) == IoStatus::kOk) {
    ++n;
    if (got) got->push_back(f);
  }
  return n;
}

// ---- The cases ---------------------------------------------------------------------------------

TEST(SocketCanKernel, TwoSocketsTalkBothWaysAndNeitherHearsItself) {
  REQUIRE_VCAN0();
  auto a = open_or_fail("vcan0");
  auto b = open_or_fail("vcan0");
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->interface_name(), "vcan0");
  ASSERT_EQ(a->send(frame(0x123, {0xDE, 0xAD, 0xBE, 0xEF, 1, 2, 3, 4})), IoStatus::kOk);
  Frame in;
  ASSERT_EQ(b->receive(in, 2'000'000'000), IoStatus::kOk);
  EXPECT_TRUE(same_payload(in, frame(0x123, {0xDE, 0xAD, 0xBE, 0xEF, 1, 2, 3, 4})));
  // The kernel loops a socket's frames to the other sockets, not back to the sender.
  EXPECT_EQ(a->receive(in, 100'000'000), IoStatus::kTimeout);

  ASSERT_EQ(b->send(frame(0x7FF, {9, 8, 7})), IoStatus::kOk);
  ASSERT_EQ(b->send(frame(0x000, {})), IoStatus::kOk);
  ASSERT_EQ(a->receive(in, 2'000'000'000), IoStatus::kOk);
  EXPECT_EQ(in.id, 0x7FF);
  EXPECT_EQ(in.dlc, 3);
  EXPECT_EQ((std::array<std::uint8_t, 3>{in.data[0], in.data[1], in.data[2]}),
            (std::array<std::uint8_t, 3>{9, 8, 7}));
  for (std::size_t i = 3; i < 8; ++i) EXPECT_EQ(in.data[i], 0) << "byte " << i << " past dlc";
  ASSERT_EQ(a->receive(in, 2'000'000'000), IoStatus::kOk);
  EXPECT_EQ(in.id, 0);
  EXPECT_EQ(in.dlc, 0);
  EXPECT_EQ(b->receive(in, 0), IoStatus::kTimeout);

  EXPECT_EQ(a->status().tx_frames, 1u);
  EXPECT_EQ(a->status().rx_frames, 2u);
  EXPECT_EQ(b->status().tx_frames, 2u);
  EXPECT_EQ(b->status().rx_frames, 1u);
  EXPECT_EQ(a->status().rx_dropped + b->status().rx_dropped, 0u);
  EXPECT_EQ(a->status().state, BusState::kErrorActive);
}

TEST(SocketCanKernel, ReceiveTimestampsAreTheKernelsRealtimeClockInOrder) {
  REQUIRE_VCAN0();
  auto tx = open_or_fail("vcan0");
  auto rx = open_or_fail("vcan0");
  ASSERT_TRUE(tx && rx);
  const std::int64_t before = realtime_ns();
  constexpr int kFrames = 20;
  for (int i = 0; i < kFrames; ++i)
    ASSERT_EQ(tx->send(frame(0x300, {static_cast<std::uint8_t>(i)})), IoStatus::kOk);
  std::vector<Frame> got;
  ASSERT_EQ(drain(*rx, &got), kFrames);
  const std::int64_t after = realtime_ns();
  std::int64_t prev = 0;
  for (int i = 0; i < kFrames; ++i) {
    const Frame& f = got[static_cast<std::size_t>(i)];
    EXPECT_EQ(f.data[0], i) << "frames arrive in the order sent";
    // CLOCK_REALTIME as the header says: between the reads around the exchange.
    EXPECT_GE(f.timestamp_ns, before) << "frame " << i;
    EXPECT_LE(f.timestamp_ns, after) << "frame " << i;
    EXPECT_GE(f.timestamp_ns, prev) << "frame " << i;
    prev = f.timestamp_ns;
  }
  std::printf("timestamps: first frame %.1f us after the send loop began, spread %.1f us\n",
              static_cast<double>(got.front().timestamp_ns - before) * 1e-3,
              static_cast<double>(got.back().timestamp_ns - got.front().timestamp_ns) * 1e-3);
}

TEST(SocketCanKernel, TheKernelFiltersOrTheListAndRefuseExtendedAndRemoteFrames) {
  REQUIRE_VCAN0();
  auto tx = open_or_fail("vcan0");
  auto rx = open_or_fail("vcan0");
  auto all = open_or_fail("vcan0");  // no filters set: accepts anything the kernel delivers
  RawSocket raw("vcan0");
  ASSERT_TRUE(tx && rx && all && raw.ok());

  // Two filters OR'ed: an exact id and a block of 16.
  const Filter two[] = {{0x0A5, 0x7FF}, {0x240, 0x7F0}};
  ASSERT_TRUE(rx->set_filters(two));
  for (const std::uint16_t id :
       std::initializer_list<std::uint16_t>{0x0A4, 0x0A5, 0x0A6, 0x23F, 0x240, 0x24F, 0x250, 0x4A5})
    ASSERT_EQ(tx->send(frame(id, {static_cast<std::uint8_t>(id)})), IoStatus::kOk);
  // Extended and remote frames whose low 11 bits would pass: the filter's EFF/RTR bits refuse
  // them in the kernel, so they never reach user space.
  ASSERT_EQ(raw.write(CAN_EFF_FLAG | 0x0A5, {1}), "");
  ASSERT_EQ(raw.write(CAN_RTR_FLAG | 0x0A5, {}), "");
  std::vector<Frame> got;
  ASSERT_EQ(drain(*rx, &got), 3);
  EXPECT_EQ(got[0].id, 0x0A5);
  EXPECT_EQ(got[1].id, 0x240);
  EXPECT_EQ(got[2].id, 0x24F);
  EXPECT_EQ(rx->status().rx_invalid, 0u);

  // Without filters the kernel hands over extended and remote frames too: the backend refuses
  // them (counted), never returns them, and carries on with the next data frame.
  got.clear();
  EXPECT_EQ(drain(*all, &got), 8);
  EXPECT_EQ(all->status().rx_invalid, 2u);

  // Replaced, not added to.
  const Filter one[] = {{0x100, 0x7FF}};
  ASSERT_TRUE(rx->set_filters(one));
  ASSERT_EQ(tx->send(frame(0x0A5, {1})), IoStatus::kOk);
  ASSERT_EQ(tx->send(frame(0x100, {2})), IoStatus::kOk);
  got.clear();
  ASSERT_EQ(drain(*rx, &got), 1);
  EXPECT_EQ(got[0].id, 0x100);

  // An empty list accepts nothing.
  ASSERT_TRUE(rx->set_filters({}));
  ASSERT_EQ(tx->send(frame(0x100, {3})), IoStatus::kOk);
  EXPECT_EQ(drain(*rx), 0);

  // 64 filters are taken; more are refused (and the old set stays).
  std::vector<Filter> many(64);
  for (std::size_t i = 0; i < many.size(); ++i)
    many[i] = {static_cast<std::uint16_t>(0x600U + i), 0x7FF};
  ASSERT_TRUE(rx->set_filters(many));
  ASSERT_EQ(tx->send(frame(0x63F, {4})), IoStatus::kOk);
  ASSERT_EQ(tx->send(frame(0x640, {5})), IoStatus::kOk);
  got.clear();
  ASSERT_EQ(drain(*rx, &got), 1);
  EXPECT_EQ(got[0].id, 0x63F);
  many.push_back({0x640, 0x7FF});
  EXPECT_FALSE(rx->set_filters(many));
}

TEST(SocketCanKernel, ErrorFramesDriveTheBusStateThroughBusOffAndRestart) {
  REQUIRE_VCAN0();
  auto bus = open_or_fail("vcan0");
  auto peer = open_or_fail("vcan0");
  RawSocket controller("vcan0");  // plays the controller's driver, which vcan does not have
  ASSERT_TRUE(bus && peer && controller.ok());
  // Error frames come through CAN_RAW_ERR_FILTER, whatever the data filters say.
  ASSERT_TRUE(bus->set_filters({}));
  Frame in;

  ASSERT_EQ(controller.error_frame(CAN_ERR_CRTL, {0, CAN_ERR_CRTL_TX_WARNING, 0, 0, 0, 0, 0, 0}),
            "");
  EXPECT_EQ(bus->receive(in, 200'000'000), IoStatus::kTimeout) << "error frames are never returned";
  EXPECT_EQ(bus->status().state, BusState::kErrorWarning);

  ASSERT_EQ(controller.error_frame(CAN_ERR_CRTL | CAN_ERR_CNT,
                                   {0, CAN_ERR_CRTL_TX_PASSIVE, 0, 0, 0, 0, 136, 7}),
            "");
  ASSERT_EQ(
      controller.error_frame(CAN_ERR_PROT | CAN_ERR_ACK, {0, 0, CAN_ERR_PROT_BIT, 0, 0, 0, 0, 0}),
      "");
  EXPECT_EQ(bus->receive(in, 200'000'000), IoStatus::kTimeout);
  EXPECT_EQ(bus->status().state, BusState::kErrorPassive);
  EXPECT_EQ(bus->status().tx_error_counter, 136);
  EXPECT_EQ(bus->status().rx_error_counter, 7);
  EXPECT_EQ(bus->status().protocol_errors, 1u);
  EXPECT_EQ(bus->status().ack_errors, 1u);

  ASSERT_EQ(controller.error_frame(CAN_ERR_BUSOFF, {}), "");
  EXPECT_EQ(bus->receive(in, 200'000'000), IoStatus::kTimeout);
  EXPECT_EQ(bus->status().state, BusState::kBusOff);
  EXPECT_EQ(bus->status().bus_off_events, 1u);
  // While bus-off the backend refuses to send, and counts it.
  EXPECT_EQ(bus->send(frame(0x111, {1})), IoStatus::kBusOff);
  EXPECT_EQ(bus->status().tx_dropped, 1u);
  EXPECT_EQ(bus->status().tx_frames, 0u);
  EXPECT_EQ(peer->receive(in, 100'000'000), IoStatus::kTimeout) << "nothing went out while bus-off";

  // The kernel's restart (restart-ms) reports CAN_ERR_RESTARTED: back to error-active, sending.
  ASSERT_EQ(controller.error_frame(CAN_ERR_RESTARTED, {}), "");
  EXPECT_EQ(bus->receive(in, 200'000'000), IoStatus::kTimeout);
  EXPECT_EQ(bus->status().state, BusState::kErrorActive);
  EXPECT_EQ(bus->status().restarts, 1u);
  ASSERT_EQ(bus->send(frame(0x111, {2})), IoStatus::kOk);
  ASSERT_EQ(peer->receive(in, 2'000'000'000), IoStatus::kOk);
  EXPECT_EQ(in.id, 0x111);
  EXPECT_EQ(in.data[0], 2);
  EXPECT_EQ(bus->status().error_frames, 5u);
  EXPECT_EQ(bus->status().rx_frames, 0u);
  // The peer saw the same error frames (every bus socket does) and counted them too.
  EXPECT_EQ(peer->status().error_frames, 5u);
  EXPECT_EQ(peer->status().state, BusState::kErrorActive);

  // A data frame heard from the bus also means the controller is back on it.
  ASSERT_EQ(controller.error_frame(CAN_ERR_BUSOFF, {}), "");
  ASSERT_EQ(controller.write(0x222, {7}), "");
  ASSERT_EQ(peer->receive(in, 2'000'000'000), IoStatus::kOk);
  EXPECT_EQ(in.id, 0x222);
  EXPECT_EQ(peer->status().bus_off_events, 2u);
  EXPECT_EQ(peer->status().state, BusState::kErrorActive);
}

TEST(SocketCanKernel, AFullReceiveQueueIsCountedAsDroppedFrames) {
  REQUIRE_VCAN0();
  auto tx = open_or_fail("vcan0");
  auto rx = open_or_fail("vcan0");
  ASSERT_TRUE(tx && rx);
  const int small = 0;  // the kernel rounds up to its minimum: a handful of frames
  ASSERT_EQ(::setsockopt(rx->fd(), SOL_SOCKET, SO_RCVBUF, &small, sizeof small), 0);
  constexpr int kBurst = 200;
  int sent = 0;
  for (int i = 0; i < kBurst; ++i)
    if (tx->send(frame(0x400, {static_cast<std::uint8_t>(i)})) == IoStatus::kOk) ++sent;
  EXPECT_EQ(sent, kBurst);
  const int queued = drain(*rx);
  // The kernel reports the drop count (SO_RXQ_OVFL) with the next frame it queues.
  ASSERT_EQ(tx->send(frame(0x401, {})), IoStatus::kOk);
  Frame in;
  ASSERT_EQ(rx->receive(in, 2'000'000'000), IoStatus::kOk);
  EXPECT_EQ(in.id, 0x401);
  const BusStatus s = rx->status();
  std::printf("burst of %d: %d queued, %llu dropped by the kernel\n", sent, queued,
              static_cast<unsigned long long>(s.rx_dropped));
  EXPECT_GT(s.rx_dropped, 0u);
  EXPECT_EQ(s.rx_frames + s.rx_dropped, static_cast<std::uint64_t>(sent) + 1)
      << "every frame either delivered or counted as dropped";
  // The count is a running total: a second burst adds only its own drops.
  const std::uint64_t first = s.rx_dropped;
  for (int i = 0; i < kBurst; ++i) ASSERT_EQ(tx->send(frame(0x402, {})), IoStatus::kOk);
  drain(*rx);
  ASSERT_EQ(tx->send(frame(0x403, {})), IoStatus::kOk);
  ASSERT_EQ(rx->receive(in, 2'000'000'000), IoStatus::kOk);
  EXPECT_EQ(rx->status().rx_frames + rx->status().rx_dropped,
            static_cast<std::uint64_t>(sent) + 1 + kBurst + 1);
  EXPECT_GT(rx->status().rx_dropped, first);
}

TEST(SocketCanKernel, TheLinkGoingDownIsReportedAndTrafficResumesWhenItComesBack) {
  REQUIRE_VCAN0();
  auto tx = open_or_fail("vcan0");
  auto rx = open_or_fail("vcan0");
  ASSERT_TRUE(tx && rx);
  const LinkUpAtExit restore{"vcan0"};
  ASSERT_EQ(set_link_up("vcan0", false), "");
  Frame in;
  EXPECT_EQ(tx->send(frame(0x500, {1})), IoStatus::kClosed);
  EXPECT_EQ(tx->last_errno(), ENETDOWN);
  EXPECT_EQ(rx->receive(in, 200'000'000), IoStatus::kClosed)
      << "the kernel's ENETDOWN reaches receive()";
  EXPECT_EQ(rx->last_errno(), ENETDOWN);
  ASSERT_EQ(set_link_up("vcan0", true), "");
  // Back up: the same sockets carry traffic again, the first frame included.
  EXPECT_EQ(tx->send(frame(0x500, {2})), IoStatus::kOk) << "errno " << tx->last_errno();
  ASSERT_EQ(rx->receive(in, 2'000'000'000), IoStatus::kOk) << "errno " << rx->last_errno();
  EXPECT_EQ(in.data[0], 2);
  EXPECT_EQ(tx->status().tx_frames, 1u);
  EXPECT_EQ(tx->status().tx_dropped, 1u);
}

TEST(SocketCanKernel, AnIdleSocketThroughALinkBounceSendsAndReceivesOnceItIsBack) {
  REQUIRE_VCAN0();
  // The kernel leaves ENETDOWN pending on every socket bound to the link; one that did nothing
  // while it was down finds it on its next call, although the link is up again by then.
  auto idle = open_or_fail("vcan0");
  auto peer = open_or_fail("vcan0");
  ASSERT_TRUE(idle && peer);
  const LinkUpAtExit restore{"vcan0"};
  ASSERT_EQ(set_link_up("vcan0", false), "");
  ASSERT_EQ(set_link_up("vcan0", true), "");
  EXPECT_EQ(idle->send(frame(0x501, {1})), IoStatus::kOk) << "errno " << idle->last_errno();
  Frame in;
  ASSERT_EQ(peer->receive(in, 2'000'000'000), IoStatus::kOk) << "errno " << peer->last_errno();
  EXPECT_EQ(in.id, 0x501);
  ASSERT_EQ(peer->send(frame(0x502, {2})), IoStatus::kOk) << "errno " << peer->last_errno();
  ASSERT_EQ(idle->receive(in, 2'000'000'000), IoStatus::kOk) << "errno " << idle->last_errno();
  EXPECT_EQ(in.id, 0x502);
}

TEST(SocketCanKernel, AnInterfaceThatGoesAwayClosesTheBus) {
  REQUIRE_VCAN0();
  const std::string e = create_vcan("vcan7");
  if (!e.empty()) GTEST_SKIP() << "cannot create vcan7 here: " << e;
  const LinkDeletedAtExit remove{"vcan7"};
  ASSERT_EQ(set_link_up("vcan7", true), "");
  auto bus = open_or_fail("vcan7");
  auto peer = open_or_fail("vcan7");
  ASSERT_TRUE(bus && peer);
  ASSERT_EQ(peer->send(frame(0x10, {1})), IoStatus::kOk);
  Frame in;
  ASSERT_EQ(bus->receive(in, 2'000'000'000), IoStatus::kOk);
  ASSERT_EQ(delete_link("vcan7"), "");
  EXPECT_EQ(bus->receive(in, 200'000'000), IoStatus::kClosed);
  EXPECT_EQ(bus->last_errno(), ENODEV);
  EXPECT_EQ(bus->receive(in, 100'000'000), IoStatus::kClosed) << "and stays closed";
  EXPECT_EQ(bus->send(frame(0x10, {2})), IoStatus::kClosed);
  // A new interface of the same name is a new link: the old socket stays closed.
  ASSERT_EQ(create_vcan("vcan7"), "");
  ASSERT_EQ(set_link_up("vcan7", true), "");
  EXPECT_EQ(bus->send(frame(0x10, {3})), IoStatus::kClosed);
  EXPECT_EQ(bus->receive(in, 0), IoStatus::kClosed);
  auto fresh = open_or_fail("vcan7");
  ASSERT_TRUE(fresh);
  EXPECT_EQ(fresh->send(frame(0x10, {4})), IoStatus::kOk);
  // Found by send() first, the interface's removal closes receive() too.
  auto other = open_or_fail("vcan7");
  ASSERT_TRUE(other);
  ASSERT_EQ(delete_link("vcan7"), "");
  EXPECT_EQ(other->send(frame(0x10, {5})), IoStatus::kClosed);
  EXPECT_EQ(other->last_errno(), ENXIO);
  EXPECT_EQ(other->receive(in, 0), IoStatus::kClosed);
  EXPECT_EQ(other->receive(in, 0), IoStatus::kClosed);
}

TEST(SocketCanKernel, OpeningSaysWhatIsWrongWithTheInterface) {
  REQUIRE_VCAN0();
  std::string err;
  EXPECT_EQ(SocketCanBus::open("lo", &err), nullptr);
  EXPECT_NE(err.find("CAN interface 'lo'"), std::string::npos) << err;
  EXPECT_NE(err.find("not a CAN interface"), std::string::npos) << err;
  EXPECT_EQ(SocketCanBus::open("nosuchcan7", &err), nullptr);
  EXPECT_NE(err.find("no such interface"), std::string::npos) << err;
  EXPECT_EQ(SocketCanBus::open("vcan0", &err) != nullptr, true) << err;
}

TEST(SocketCanKernel, TheDescriptorPollsReadableWhenAFrameWaits) {
  REQUIRE_VCAN0();
  auto tx = open_or_fail("vcan0");
  auto rx = open_or_fail("vcan0");
  ASSERT_TRUE(tx && rx);
  pollfd p{rx->fd(), POLLIN, 0};
  EXPECT_EQ(::poll(&p, 1, 0), 0);
  ASSERT_EQ(tx->send(frame(0x42, {1})), IoStatus::kOk);
  p.revents = 0;
  EXPECT_EQ(::poll(&p, 1, 2000), 1);
  EXPECT_TRUE(p.revents & POLLIN);
  Frame in;
  EXPECT_EQ(rx->receive(in, 0), IoStatus::kOk);
  // The receive timeout, measured (not asserted: the guest runs under emulation).
  timespec t0{}, t1{};
  clock_gettime(CLOCK_MONOTONIC, &t0);
  EXPECT_EQ(rx->receive(in, 20'000'000), IoStatus::kTimeout);
  clock_gettime(CLOCK_MONOTONIC, &t1);
  std::printf("receive(20 ms) with nothing on the bus returned after %.2f ms\n",
              static_cast<double>(t1.tv_sec - t0.tv_sec) * 1e3 +
                  static_cast<double>(t1.tv_nsec - t0.tv_nsec) * 1e-6);
}

// The servo-DAQ protocol (docs/protocols/daq.md) between a host and a DAQ end on vcan0, each with
// the acceptance filters drivesim-daq and drivesim-rig-sim set, and a stranger on the bus.
TEST(SocketCanKernel, TheDaqProtocolRunsBetweenTwoFilteredEnds) {
  REQUIRE_VCAN0();
  namespace pd = protocol::daq;
  auto host = open_or_fail("vcan0");
  auto daq = open_or_fail("vcan0");
  auto stranger = open_or_fail("vcan0");
  ASSERT_TRUE(host && daq && stranger);
  const Filter host_filters[] = {{pd::kFaultId, 0x7FF},
                                 {pd::kPositionId0, 0x7FE},
                                 {pd::kPressureAId0, 0x7FC},
                                 {pd::kStatusId, 0x7FF}};
  const Filter daq_filters[] = {{pd::kControlId, 0x7FF}, {pd::kValveCommandId0, 0x7FE}};
  ASSERT_TRUE(host->set_filters(host_filters));
  ASSERT_TRUE(daq->set_filters(daq_filters));

  constexpr int kCycles = 100;
  pd::CounterTracker cmd_track[2], pos_track[2];
  int commands = 0, positions = 0, refused = 0, heard = 0;
  for (int c = 0; c < kCycles; ++c) {
    const auto counter = static_cast<std::uint8_t>(c);
    std::array<double, pd::kActuators> cmd{};
    for (int a = 0; a < pd::kActuators; ++a) cmd[static_cast<std::size_t>(a)] = 0.1 * a - 0.25;
    std::array<Frame, 2> out;
    ASSERT_EQ(pd::encode_valve_commands(cmd, counter, true, out), pd::DaqError::kNone);
    for (const Frame& f : out) ASSERT_EQ(host->send(f), IoStatus::kOk);
    ASSERT_EQ(stranger->send(frame(0x555, {counter})), IoStatus::kOk);  // nobody's id
    // The DAQ end: both command frames of the cycle, in order, fresh.
    for (int g = 0; g < 2; ++g) {
      Frame in;
      ASSERT_EQ(daq->receive(in, 2'000'000'000), IoStatus::kOk) << "cycle " << c;
      pd::ValveCommandFrame vc;
      if (pd::decode(in, vc, cmd_track[g]) != pd::DaqError::kNone || vc.group != g) {
        ++refused;
        continue;
      }
      ++commands;
      EXPECT_NEAR(vc.command[1], cmd[static_cast<std::size_t>(g * 3 + 1)], 1.0 / pd::kCommandScale);
      EXPECT_TRUE(vc.enable);
      pd::PositionFrame pos;
      pos.group = vc.group;
      pos.counter = counter;
      pos.enabled = 0x7;
      for (int i = 0; i < pd::kPerFrame; ++i)
        pos.length_m[static_cast<std::size_t>(i)] = 1.5 + 0.001 * c + 0.01 * i;
      Frame f;
      ASSERT_EQ(pd::encode(pos, f), pd::DaqError::kNone);
      ASSERT_EQ(daq->send(f), IoStatus::kOk);
    }
    // The host end: the two position frames.
    for (int g = 0; g < 2; ++g) {
      Frame in;
      ASSERT_EQ(host->receive(in, 2'000'000'000), IoStatus::kOk) << "cycle " << c;
      pd::PositionFrame pos;
      if (pd::decode(in, pos, pos_track[g]) != pd::DaqError::kNone || pos.group != g) {
        ++refused;
        continue;
      }
      ++positions;
      EXPECT_NEAR(pos.length_m[2], 1.5 + 0.001 * c + 0.02, pd::kLengthLsbM);
    }
    // The stranger: the cycle's two commands and two positions, in the order they went out.
    for (const std::uint16_t id :
         {pd::kValveCommandId0, pd::kValveCommandId1, pd::kPositionId0, pd::kPositionId1}) {
      Frame in;
      if (stranger->receive(in, 2'000'000'000) == IoStatus::kOk && in.id == id) ++heard;
    }
  }
  EXPECT_EQ(commands, 2 * kCycles);
  EXPECT_EQ(positions, 2 * kCycles);
  EXPECT_EQ(refused, 0);
  EXPECT_EQ(heard, 4 * kCycles) << "the stranger (no filters) heard everything but its own";
  for (int g = 0; g < 2; ++g) {
    EXPECT_EQ(cmd_track[g].gaps() + cmd_track[g].stale(), 0u);
    EXPECT_EQ(pos_track[g].gaps() + pos_track[g].stale(), 0u);
  }
  // The kernel's filters kept the stranger's frames and each end's own traffic out.
  Frame in;
  EXPECT_EQ(host->receive(in, 100'000'000), IoStatus::kTimeout);
  EXPECT_EQ(daq->receive(in, 0), IoStatus::kTimeout);
  EXPECT_EQ(host->status().rx_frames, 2u * kCycles);
  EXPECT_EQ(daq->status().rx_frames, 2u * kCycles);
  EXPECT_EQ(stranger->receive(in, 0), IoStatus::kTimeout);
  EXPECT_EQ(stranger->status().rx_dropped, 0u);
}

TEST(SocketCanKernel, CanFdFramesNeverReachTheClassicBackend) {
  REQUIRE_VCAN0();
  // vcan7 as a CAN FD link (MTU 72), so vcan0 stays as the other cases expect it.
  const std::string e = create_vcan("vcan7");
  if (!e.empty()) GTEST_SKIP() << "cannot create vcan7 here: " << e;
  const LinkDeletedAtExit remove{"vcan7"};
  ASSERT_EQ(set_mtu("vcan7", CANFD_MTU), "");
  ASSERT_EQ(set_link_up("vcan7", true), "");
  auto bus = open_or_fail("vcan7");
  ASSERT_TRUE(bus);
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  ASSERT_GE(fd, 0);
  const int on = 1;
  ASSERT_EQ(::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on), 0);
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(::if_nametoindex("vcan7"));
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  canfd_frame fd_frame{};
  fd_frame.can_id = 0x123;
  fd_frame.len = 12;
  fd_frame.flags = CANFD_BRS;
  EXPECT_EQ(::write(fd, &fd_frame, sizeof fd_frame), static_cast<ssize_t>(sizeof fd_frame))
      << err_text(errno);
  can_frame classic{};
  classic.can_id = 0x124;
  classic.len = 2;
  classic.data[0] = 0xAB;
  EXPECT_EQ(::write(fd, &classic, sizeof classic), static_cast<ssize_t>(sizeof classic))
      << err_text(errno);
  ::close(fd);
  // The backend never enables CAN_RAW_FD_FRAMES: the kernel keeps the FD frame from it, and the
  // classic frame from the same FD-capable sender arrives as usual.
  std::vector<Frame> got;
  ASSERT_EQ(drain(*bus, &got), 1);
  EXPECT_EQ(got[0].id, 0x124);
  EXPECT_EQ(got[0].data[0], 0xAB);
  EXPECT_EQ(bus->status().rx_invalid, 0u);
}

}  // namespace
}  // namespace drivesim::can
