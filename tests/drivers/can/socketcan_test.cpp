// The SocketCAN backend (drivers/can/src/socketcan.cpp). The error-frame decoding is pure and
// always tested. The live tests need a kernel with CAN and a vcan interface: they skip (with the
// reason) where the machine has neither, and never fail because of the machine.
#include "drivesim/can/socketcan.hpp"

#include <gtest/gtest.h>
#include <net/if.h>

#include <cstdlib>
#include <string>

// <linux/can/error.h> values, spelled out so the test reads as the kernel's documentation.
constexpr std::uint32_t kErrFlag = 0x20000000U;
constexpr std::uint32_t kErrLostArb = 0x002, kErrCrtl = 0x004, kErrProt = 0x008, kErrAck = 0x020,
                        kErrBusOff = 0x040, kErrRestarted = 0x100, kErrCnt = 0x200;
constexpr std::uint8_t kCrtlRxWarning = 0x04, kCrtlTxPassive = 0x20, kCrtlActive = 0x40,
                       kCrtlRxOverflow = 0x01;

namespace drivesim::can {
namespace {

using Data = std::array<std::uint8_t, 8>;

TEST(SocketCanErrorFrames, FollowTheControllerStateAndCountClasses) {
  BusStatus s;
  Data d{};
  d[1] = kCrtlRxWarning;
  apply_error_frame(kErrFlag | kErrCrtl, d, s);
  EXPECT_EQ(s.state, BusState::kErrorWarning);
  d[1] = kCrtlTxPassive;
  d[6] = 130;
  d[7] = 5;
  apply_error_frame(kErrFlag | kErrCrtl | kErrCnt, d, s);
  EXPECT_EQ(s.state, BusState::kErrorPassive);
  EXPECT_EQ(s.tx_error_counter, 130);
  EXPECT_EQ(s.rx_error_counter, 5);
  apply_error_frame(kErrFlag | kErrBusOff, Data{}, s);
  EXPECT_EQ(s.state, BusState::kBusOff);
  EXPECT_EQ(s.bus_off_events, 1u);
  apply_error_frame(kErrFlag | kErrBusOff, Data{}, s);  // repeated report: one event
  EXPECT_EQ(s.bus_off_events, 1u);
  d[1] = kCrtlActive;  // a stale state report does not lift bus-off
  apply_error_frame(kErrFlag | kErrCrtl, d, s);
  EXPECT_EQ(s.state, BusState::kBusOff);
  apply_error_frame(kErrFlag | kErrRestarted, Data{}, s);
  EXPECT_EQ(s.state, BusState::kErrorActive);
  EXPECT_EQ(s.restarts, 1u);
  apply_error_frame(kErrFlag | kErrProt | kErrAck | kErrLostArb, Data{}, s);
  EXPECT_EQ(s.protocol_errors, 1u);
  EXPECT_EQ(s.ack_errors, 1u);
  EXPECT_EQ(s.arbitration_lost, 1u);
  d[1] = kCrtlRxOverflow;
  apply_error_frame(kErrFlag | kErrCrtl, d, s);
  EXPECT_EQ(s.rx_dropped, 1u);
  EXPECT_EQ(s.error_frames, 8u);
  EXPECT_EQ(s.state, BusState::kErrorActive);
}

TEST(SocketCan, OpenFailsWithAClearMessageWhereItCannotWork) {
  std::string why;
  std::string err;
  if (!socketcan_available(&why)) {
    // This machine: no CAN in the kernel. The backend must say so, naming the interface.
    EXPECT_EQ(SocketCanBus::open("can0", &err), nullptr);
    EXPECT_NE(err.find("CAN interface 'can0'"), std::string::npos) << err;
    EXPECT_NE(err.find("no SocketCAN"), std::string::npos) << err;
    EXPECT_NE(why.find("socket(PF_CAN"), std::string::npos) << why;
  } else {
    EXPECT_EQ(SocketCanBus::open("nosuchcan7", &err), nullptr);
    EXPECT_NE(err.find("no such interface"), std::string::npos) << err;
  }
  EXPECT_EQ(SocketCanBus::open("", &err), nullptr);
  EXPECT_NE(err.find("not a valid interface name"), std::string::npos) << err;
  EXPECT_EQ(SocketCanBus::open("an_interface_name_far_too_long", &err), nullptr);
}

// vcan0 if it exists or can be made here; an empty string (and the reason) otherwise.
std::string vcan(std::string* why) {
  if (!socketcan_available(why)) return {};
  if (::if_nametoindex("vcan0") == 0 &&
      std::system("ip link add dev vcan0 type vcan >/dev/null 2>&1 && "
                  "ip link set up vcan0 >/dev/null 2>&1") != 0) {
    *why =
        "no vcan0 interface and 'ip link add dev vcan0 type vcan' failed (no vcan module or "
        "no CAP_NET_ADMIN)";
    return {};
  }
  return "vcan0";
}

TEST(SocketCanLive, FramesFiltersAndTimestampsOnVcan) {
  std::string why;
  const std::string ifname = vcan(&why);
  if (ifname.empty()) GTEST_SKIP() << "SocketCAN not testable on this machine: " << why;
  std::string err;
  auto tx = SocketCanBus::open(ifname, &err);
  ASSERT_TRUE(tx) << err;
  auto rx = SocketCanBus::open(ifname, &err);
  ASSERT_TRUE(rx) << err;
  Frame none;
  EXPECT_EQ(rx->receive(none, 0), IoStatus::kTimeout);
  const Filter f[] = {{0x180, 0x7F0}};
  ASSERT_TRUE(rx->set_filters(f));
  for (const std::uint16_t id : std::initializer_list<std::uint16_t>{0x110, 0x181, 0x200, 0x18F}) {
    Frame out;
    out.id = id;
    out.dlc = 8;
    out.data = {1, 2, 3, 4, 5, 6, 7, static_cast<std::uint8_t>(id)};
    ASSERT_EQ(tx->send(out), IoStatus::kOk);
  }
  Frame in;
  ASSERT_EQ(rx->receive(in, 5'000'000'000), IoStatus::kOk);
  EXPECT_EQ(in.id, 0x181);
  EXPECT_EQ(in.data[7], 0x81);
  EXPECT_GT(in.timestamp_ns, 0);
  ASSERT_EQ(rx->receive(in, 5'000'000'000), IoStatus::kOk);
  EXPECT_EQ(in.id, 0x18F);
  EXPECT_EQ(rx->receive(in, 0), IoStatus::kTimeout);
  EXPECT_EQ(rx->status().rx_frames, 2u);
  EXPECT_EQ(tx->status().tx_frames, 4u);
  Frame bad;
  bad.id = 0x800;
  EXPECT_EQ(tx->send(bad), IoStatus::kInvalid);
}

}  // namespace
}  // namespace drivesim::can
