// Choosing the CAN backend by configuration (drivers/can/src/open_bus.cpp).
#include "drivesim/can/open_bus.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "drivesim/can/socketcan.hpp"
#include "drivesim/config/reader.hpp"

namespace drivesim::can {
namespace {

BusSettings parse(const std::string& text) {
  const auto doc = config::Document::parse(text, "rig.toml");
  config::TableReader root(doc);
  config::TableReader bus = root.table("bus");
  BusSettings s = read_bus_settings(bus);
  bus.finish();
  return s;
}

std::string error_of(const std::string& text) {
  try {
    parse(text);
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no error for:\n" << text;
  return {};
}

TEST(OpenBus, ReadsBothBackends) {
  BusSettings s = parse("[bus]\nbackend = \"socketcan\"\ninterface = \"can0\"\n");
  EXPECT_EQ(s.backend, BusBackend::kSocketCan);
  EXPECT_EQ(s.interface, "can0");
  s = parse(
      "[bus]\nbackend = \"sim\"\nsocket = \"/tmp/a.can\"\npeer = \"/tmp/b.can\"\n"
      "drop_every_n = 10\ndelay_ms = 2.5\n");
  EXPECT_EQ(s.backend, BusBackend::kSim);
  EXPECT_EQ(s.socket_path, "/tmp/a.can");
  EXPECT_EQ(s.sim.drop_every_n, 10u);
  EXPECT_EQ(s.sim.delay_ns, 2'500'000);
  EXPECT_EQ(s.sim.loss_probability, 0.0);
}

TEST(OpenBus, ErrorsNameLineAndKey) {
  std::string e = error_of("[bus]\nbackend = \"usb\"\n");
  EXPECT_NE(e.find("rig.toml:2:"), std::string::npos) << e;
  EXPECT_NE(e.find("bus.backend"), std::string::npos) << e;
  e = error_of("[bus]\nbackend = \"sim\"\nsocket = \"relative.can\"\npeer = \"/tmp/b\"\n");
  EXPECT_NE(e.find("bus.socket"), std::string::npos) << e;
  EXPECT_NE(e.find("absolute"), std::string::npos) << e;
  e = error_of("[bus]\nbackend = \"sim\"\nsocket = \"/tmp/b\"\npeer = \"/tmp/b\"\n");
  EXPECT_NE(e.find("bus.peer"), std::string::npos) << e;
  e = error_of(
      "[bus]\nbackend = \"sim\"\nsocket = \"/tmp/a\"\npeer = \"/tmp/b\"\n"
      "loss_probability = 1.5\n");
  EXPECT_NE(e.find("bus.loss_probability"), std::string::npos) << e;
  // A key of the other backend is refused, not ignored.
  e = error_of("[bus]\nbackend = \"socketcan\"\ninterface = \"can0\"\nsocket = \"/tmp/a\"\n");
  EXPECT_NE(e.find("socket"), std::string::npos) << e;
}

TEST(OpenBus, OpensTheSimulatedBusAndReportsSocketCanErrors) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("dsopen." + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  BusSettings a;
  a.backend = BusBackend::kSim;
  a.socket_path = (dir / "a").string();
  a.peer_path = (dir / "b").string();
  BusSettings b = a;
  std::swap(b.socket_path, b.peer_path);
  std::string err;
  auto ba = open_bus(a, &err);
  ASSERT_TRUE(ba) << err;
  auto bb = open_bus(b, &err);
  ASSERT_TRUE(bb) << err;
  Frame f;
  f.id = 0x110;
  f.dlc = 1;
  f.data[0] = 42;
  ASSERT_EQ(ba->send(f), IoStatus::kOk);
  Frame g;
  ASSERT_EQ(bb->receive(g, 5'000'000'000), IoStatus::kOk);
  EXPECT_EQ(g.data[0], 42);
  BusSettings c;
  c.backend = BusBackend::kSim;
  c.socket_path = "/nonexistent-dir/x.can";
  c.peer_path = "/tmp/y.can";
  EXPECT_FALSE(open_bus(c, &err));
  EXPECT_NE(err.find("/nonexistent-dir/x.can"), std::string::npos) << err;
  BusSettings d;
  d.backend = BusBackend::kSocketCan;
  d.interface = "nosuchcan9";
  EXPECT_FALSE(open_bus(d, &err));
  EXPECT_NE(err.find("CAN interface 'nosuchcan9'"), std::string::npos) << err;
  ba.reset();
  bb.reset();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace drivesim::can
