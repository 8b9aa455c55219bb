// drivesim-bridge and its --echo subscriber as processes with a live drivesim-core: every tick
// arrives in order (through iceoryx shared memory and through UDP on lo), the loopback
// configuration stays on lo without multicast, and the topics cross a veth pair into a second
// network namespace. No timing is asserted: figures are printed.
//
// A test that cannot run here exits 77 (ctest: skipped) and says why: no iox-roudi for the
// shared-memory case (scripts/test starts one), no permission to create a namespace.

#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "drivesim/dds/dds.hpp"
#include "process.hpp"

namespace {

namespace fs = std::filesystem;
using drivesim::test::Result;
using drivesim::test::sh;
using drivesim::test::slurp;

const std::string kBin = DRIVESIM_BIN_DIR;
const std::string kSrc = DRIVESIM_SOURCE_DIR;
const std::string kRig = kSrc + "/config/rig.toml";

[[noreturn]] void skip(const std::string& why) {
  std::cerr << "SKIPPED: " << why << "\n";
  std::fflush(stderr);
  std::_Exit(77);
}

bool roudi_up() { return drivesim::dds::roudi_running(nullptr); }

// The tick numbers of the echo's "vehicle tick=N ..." lines, in arrival order.
std::vector<std::uint64_t> ticks_of(const std::string& out) {
  std::vector<std::uint64_t> t;
  static const std::regex re(R"(^vehicle tick=(\d+) )");
  std::istringstream in(out);
  std::string line;
  while (std::getline(in, line)) {
    std::smatch m;
    if (std::regex_search(line, m, re)) t.push_back(std::stoull(m[1]));
  }
  return t;
}

// Shell: wait (bounded) until FILE contains TEXT.
std::string wait_for(const fs::path& file, const std::string& text, int tenths = 300) {
  return "w=0; while ! grep -q '" + text + "' " + file.string() + " 2>/dev/null && [ $w -lt " +
         std::to_string(tenths) + " ]; do sleep 0.1; w=$((w+1)); done; ";
}

class DdsProcess : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/drivesim-dds-XXXXXX";
    dir_ = mkdtemp(tmpl);
    instance_ = "dds" + std::to_string(::getpid());
    // A domain of its own per test process: parallel tests never see each other's topics.
    domain_ = 100 + static_cast<int>(::getpid() % 120);
  }
  void TearDown() override {
    fs::remove_all(dir_);
    fs::remove("/dev/shm/drivesim." + instance_ + ".core");
  }

  // Echo (vehicle) ← bridge ← live core for `seconds`; returns the combined log.
  struct Run {
    Result r;
    std::string echo_out, echo_err, bridge, core;
  };
  // all_prefix runs every process that way (e.g. in a namespace); the script then also prints
  // the UDP datagrams its network namespace received during the core's run (udp_in=N).
  Run run_chain(const std::string& config, double seconds, const std::string& echo_prefix = "",
                const std::string& echo_config = "", const std::string& extra_echo = "",
                const std::string& all_prefix = "") {
    const std::string b = all_prefix + kBin + "/drivesim-bridge";
    const std::string dom = " --dds-domain " + std::to_string(domain_);
    const std::string ecfg = echo_config.empty() ? config : echo_config;
    const fs::path blog = dir_ / "bridge.log";
    std::string cmd = "cd " + dir_.string() + "\n";
    cmd += echo_prefix + b + " --echo vehicle --dds-config " + ecfg + dom +
           " --idle-exit 3 --duration 60 > echo.out 2> echo.err & E=$!\n";
    if (!extra_echo.empty()) {
      cmd += echo_prefix + b + " --echo " + extra_echo + " --dds-config " + ecfg + dom +
             " --idle-exit 3 --duration 60 > extra.out 2> extra.err & X=$!\n";
    }
    // The bridge drains nothing before the echoes have matched, and the core starts after
    // that: no fixed sleep decides whether the first ticks are seen.
    cmd += b + " --instance " + instance_ + " --dds-config " + config + dom +
           " --wait 30 --wait-subscribers " + std::to_string(extra_echo.empty() ? 1 : 2) +
           " > bridge.log 2>&1 & B=$!\n";
    cmd += wait_for(blog, "subscribers matched") + "\n";
    const std::string udp = all_prefix + "awk '/^Udp:/ && $2 ~ /^[0-9]/ {print $2}' /proc/net/snmp";
    cmd += "u0=$(" + udp + ")\n";
    cmd += all_prefix + kBin + "/drivesim-core --config " + kRig + " --instance " + instance_ +
           " --duration " + std::to_string(seconds) + " > core.log 2>&1; echo core=$?\n";
    cmd += "wait $B; echo bridge=$?; wait $E; echo echo=$?\n";
    cmd += "u1=$(" + udp + ")\necho udp_in=$((u1-u0))\n";
    if (!extra_echo.empty()) cmd += "wait $X; echo extra=$?\n";
    std::ofstream(dir_ / "run.sh") << cmd;
    Run run;
    run.r = sh("sh " + (dir_ / "run.sh").string(), 120);
    run.echo_out = slurp(dir_ / "echo.out");
    run.echo_err = slurp(dir_ / "echo.err");
    run.bridge = slurp(blog);
    run.core = slurp(dir_ / "core.log");
    return run;
  }

  // The chain delivered every tick the core ran, in order.
  void expect_every_tick(const Run& run) {
    const std::string all = run.r.out + "\n--- bridge:\n" + run.bridge + "\n--- echo:\n" +
                            run.echo_err + "\n--- core:\n" + run.core;
    EXPECT_NE(run.r.out.find("core=0"), std::string::npos) << all;
    EXPECT_NE(run.r.out.find("bridge=0"), std::string::npos) << all;
    EXPECT_NE(run.r.out.find("echo=0"), std::string::npos) << all;
    std::smatch m;
    ASSERT_TRUE(std::regex_search(run.core, m, std::regex(R"(drivesim-core: (\d+) ticks)"))) << all;
    const std::uint64_t core_ticks = std::stoull(m[1]);
    ASSERT_TRUE(
        std::regex_search(run.bridge, m, std::regex(R"(published (\d+) ticks, (\d+) gaps)")))
        << all;
    EXPECT_EQ(std::stoull(m[1]), core_ticks) << all;
    EXPECT_EQ(m[2], "0") << all;
    const auto t = ticks_of(run.echo_out);
    ASSERT_GT(core_ticks, 100u) << all;
    ASSERT_EQ(t.size(), core_ticks) << all;
    for (std::size_t i = 0; i < t.size(); ++i) {
      ASSERT_EQ(t[i], i) << "sample " << i << " out of order or missing\n" << all;
    }
    std::cout << "ticks: core " << core_ticks << ", received " << t.size() << "\n";
  }

  fs::path dir_;
  std::string instance_;
  int domain_ = 0;
};

TEST_F(DdsProcess, EveryTickArrivesInOrderThroughSharedMemory) {
  if (!roudi_up())
    skip(
        "iox-roudi is not running (scripts/test starts it: iox-roudi -c "
        "config/iceoryx/roudi.toml)");
  const Run run = run_chain(kSrc + "/config/dds/loopback.xml", 2);
  EXPECT_NE(run.bridge.find("shared memory on"), std::string::npos) << run.bridge;
  EXPECT_NE(run.echo_err.find("shared memory on"), std::string::npos) << run.echo_err;
  expect_every_tick(run);
}

TEST_F(DdsProcess, EveryTickArrivesInOrderOverUdpLoopback) {
  const Run run = run_chain(kSrc + "/config/dds/loopback-noshm.xml", 2);
  EXPECT_NE(run.bridge.find("shared memory off"), std::string::npos) << run.bridge;
  expect_every_tick(run);
}

// Shared memory really carries the samples: the same chain in a network namespace of its own
// (nothing else sends UDP there) receives next to no UDP datagrams with loopback.xml (only
// discovery and heartbeats), and at least one per sample with loopback-noshm.xml.
TEST_F(DdsProcess, SharedMemoryCarriesTheSamplesInsteadOfUdp) {
  if (!roudi_up())
    skip(
        "iox-roudi is not running (scripts/test starts it: iox-roudi -c "
        "config/iceoryx/roudi.toml)");
  const std::string ns = "drivesim-dds-shm-" + std::to_string(::getpid());
  const Result add = sh("ip netns add " + ns, 20);
  if (add.status != 0)
    skip("cannot create a network namespace here (ip netns add: " + add.out + ")");
  struct Cleanup {
    std::string ns;
    ~Cleanup() {
      sh("sh -c 'for p in $(ip netns pids " + ns + "); do kill -9 $p; done'", 10);
      sh("ip netns del " + ns, 10);
    }
  } cleanup{ns};
  ASSERT_EQ(sh("ip -n " + ns + " link set lo up", 20).status, 0);
  const std::string in_ns = "ip netns exec " + ns + " ";
  auto udp_in = [](const Run& run) {
    std::smatch m;
    EXPECT_TRUE(std::regex_search(run.r.out, m, std::regex(R"(udp_in=(\d+))"))) << run.r.out;
    return m.empty() ? 0ull : std::stoull(m[1]);
  };
  const Run shm = run_chain(kSrc + "/config/dds/loopback.xml", 2, "", "", "", in_ns);
  expect_every_tick(shm);
  const std::uint64_t shm_samples = ticks_of(shm.echo_out).size(), shm_udp = udp_in(shm);
  fs::remove(dir_ / "bridge.log");
  const Run udp = run_chain(kSrc + "/config/dds/loopback-noshm.xml", 2, "", "", "", in_ns);
  expect_every_tick(udp);
  const std::uint64_t udp_samples = ticks_of(udp.echo_out).size(), udp_udp = udp_in(udp);
  std::cout << "UDP datagrams received: shared memory " << shm_udp << " for " << shm_samples
            << " samples, UDP loopback " << udp_udp << " for " << udp_samples << " samples\n";
  EXPECT_LT(shm_udp * 10, shm_samples) << shm.r.out;
  EXPECT_GE(udp_udp, udp_samples) << udp.r.out;
}

TEST_F(DdsProcess, SharedMemoryWithoutRoudiIsAClearErrorNotAHang) {
  if (roudi_up()) skip("iox-roudi is running: this test needs a machine without it");
  const Result r = sh(kBin + "/drivesim-bridge --echo vehicle --duration 1 --dds-config " + kSrc +
                          "/config/dds/loopback.xml --dds-domain " + std::to_string(domain_),
                      30);
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("enables shared memory, but iox-roudi is not running"), std::string::npos)
      << r.out;

  // A RouDi that is there but does not answer (its socket bound, nobody reading it): the
  // participant's creation would wait forever; the program gives up after --dds-timeout.
  const int fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  ASSERT_GE(fd, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strncpy(addr.sun_path, "/tmp/roudi", sizeof addr.sun_path - 1);
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    ::close(fd);
    skip(std::string("cannot bind a stand-in /tmp/roudi: ") + std::strerror(errno));
  }
  const Result hung =
      sh(kBin + "/drivesim-bridge --echo vehicle --duration 1 --dds-timeout 3 " + "--dds-config " +
             kSrc + "/config/dds/loopback.xml --dds-domain " + std::to_string(domain_),
         60);
  ::close(fd);
  ::unlink("/tmp/roudi");
  EXPECT_EQ(hung.status, 3) << hung.out;
  EXPECT_NE(hung.out.find("did not return within 3 s"), std::string::npos) << hung.out;
}

// SIGTERM stops the bridge cleanly (exit 0, its summary printed) and hands the telemetry ring
// on: a second bridge can claim it. A core that dies is published as EVENT_CORE_LOST.
TEST_F(DdsProcess, BridgeStopsOnSigtermAndSeesADeadCore) {
  const std::string b = kBin + "/drivesim-bridge --instance " + instance_ + " --dds-config " +
                        kSrc + "/config/dds/loopback-noshm.xml --dds-domain " +
                        std::to_string(domain_) + " --wait 20";
  std::string cmd = "cd " + dir_.string() + "\n";
  cmd += kBin + "/drivesim-core -q --config " + kRig + " --instance " + instance_ +
         " --duration 30 > core.log 2>&1 & C=$!\n";
  cmd += b + " > b1.log 2>&1 & B=$!\n" + wait_for(dir_ / "b1.log", "bridging instance") + "\n";
  cmd += "sleep 0.5\nkill -TERM $B\nwait $B; echo b1=$?\n";
  cmd += b + " > b2.log 2>&1 & B=$!\n" + wait_for(dir_ / "b2.log", "bridging instance") + "\n";
  cmd += "sleep 0.5\nkill -KILL $C\nwait $C\nwait $B; echo b2=$?\n";
  std::ofstream(dir_ / "term.sh") << cmd;
  const Result r = sh("sh " + (dir_ / "term.sh").string(), 90);
  const std::string b1 = slurp(dir_ / "b1.log"), b2 = slurp(dir_ / "b2.log");
  const std::string all = r.out + "\n--- b1:\n" + b1 + "\n--- b2:\n" + b2;
  EXPECT_NE(r.out.find("b1=0"), std::string::npos) << all;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(b1, m, std::regex(R"(published (\d+) ticks, 0 gaps)"))) << all;
  EXPECT_GT(std::stoull(m[1]), 0u) << all;
  EXPECT_EQ(b2.find("already has a live reader"), std::string::npos) << all;
  EXPECT_NE(r.out.find("b2=0"), std::string::npos) << all;
  EXPECT_NE(b2.find("event core-lost"), std::string::npos) << all;
}

TEST_F(DdsProcess, BadConfigurationsAreRefusedByName) {
  const Result missing = sh(kBin + "/drivesim-bridge --echo vehicle --duration 1 --dds-config " +
                                (dir_ / "nope.xml").string(),
                            30);
  EXPECT_EQ(missing.status, 1) << missing.out;
  EXPECT_NE(missing.out.find("nope.xml: cannot read the DDS configuration"), std::string::npos)
      << missing.out;
  std::ofstream(dir_ / "bad.xml") << "<CycloneDDS><Domain><General><NoSuchElement>1</NoSuchElement>"
                                     "</General></Domain></CycloneDDS>\n";
  const Result bad =
      sh(kBin + "/drivesim-bridge --echo vehicle --duration 1 --dds-config " +
             (dir_ / "bad.xml").string() + " --dds-domain " + std::to_string(domain_),
         30);
  EXPECT_EQ(bad.status, 1) << bad.out;
  EXPECT_NE(bad.out.find("bad.xml: Cyclone DDS refused the configuration"), std::string::npos)
      << bad.out;
  const Result topic = sh(kBin + "/drivesim-bridge --echo nosuch", 30);
  EXPECT_EQ(topic.status, 2) << topic.out;
  EXPECT_NE(topic.out.find("unknown topic 'nosuch'"), std::string::npos) << topic.out;
  const Result help = sh(kBin + "/drivesim-bridge --help", 30);
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.out.find("--dds-config FILE"), std::string::npos) << help.out;
}

// The loopback configuration binds nothing but lo and joins no multicast group: the sockets of a
// running participant (ss) are on 127.0.0.1 or the wildcard, none on another address, none on
// the domain's multicast ports; Cyclone's own trace selected lo alone; the kernel shows no
// membership of Cyclone's multicast group.
class DdsLoopbackConfig : public DdsProcess, public ::testing::WithParamInterface<const char*> {};

TEST_P(DdsLoopbackConfig, StaysOnLoWithoutMulticast) {
  const std::string file = GetParam();
  if (file == "loopback.xml" && !roudi_up()) {
    skip("iox-roudi is not running (loopback.xml enables shared memory; scripts/test starts it)");
  }
  const int d = domain_;
  const fs::path trace = dir_ / "trace.log";
  const std::string cmd =
      kBin + "/drivesim-bridge --echo vehicle --duration 4 --dds-config " + kSrc + "/config/dds/" +
      file + " --dds-domain " + std::to_string(d) + " --dds-trace " + trace.string() +
      " > /dev/null 2>&1 & P=$!\n" + wait_for(trace, "add_peer_addresses") +
      "\nsleep 0.5\necho SOCKETS\nss -u -a -n -p | grep \"pid=$P,\"\necho IGMP\n"
      "cat /proc/net/igmp\nwait $P\n";
  std::ofstream(dir_ / "lo.sh") << cmd;
  const Result r = sh("sh " + (dir_ / "lo.sh").string(), 60);
  ASSERT_EQ(r.status, 0) << r.out;
  const auto sockets_at = r.out.find("SOCKETS"), igmp_at = r.out.find("IGMP");
  ASSERT_NE(sockets_at, std::string::npos);
  ASSERT_NE(igmp_at, std::string::npos);
  const std::string sockets = r.out.substr(sockets_at, igmp_at - sockets_at);
  const std::string igmp = r.out.substr(igmp_at);
  static const std::regex local_re(R"(UNCONN\s+\d+\s+\d+\s+(\S+):(\d+)\s)");
  int n = 0;
  const int mc_port = 7400 + 250 * d;  // Cyclone's discovery and data multicast ports: +0, +1
  for (auto it = std::sregex_iterator(sockets.begin(), sockets.end(), local_re);
       it != std::sregex_iterator(); ++it) {
    const std::string addr = (*it)[1];
    const int port = std::stoi((*it)[2]);
    ++n;
    EXPECT_TRUE(addr == "127.0.0.1" || addr == "0.0.0.0") << "socket bound to " << addr << "\n"
                                                          << sockets;
    EXPECT_NE(port, mc_port) << sockets;
    EXPECT_NE(port, mc_port + 1) << sockets;
    std::cout << "socket " << addr << ":" << port << "\n";
  }
  EXPECT_GE(n, 2) << r.out;  // discovery and data receive sockets, and the transmit socket
  EXPECT_EQ(igmp.find("0100FFEF"), std::string::npos) << "239.255.0.1 joined:\n" << igmp;
  const std::string t = slurp(trace);
  EXPECT_NE(t.find("selected interfaces: lo (index"), std::string::npos) << t.substr(0, 4000);
  EXPECT_NE(t.find("ownip: udp/127.0.0.1"), std::string::npos);
  EXPECT_NE(t.find("Domain/General/AllowMulticast/#text: false"), std::string::npos);
  std::smatch m;
  ASSERT_TRUE(std::regex_search(t, m, std::regex("selected interfaces: ([^\\n]*)")));
  EXPECT_EQ(std::string(m[1]).find(","), std::string::npos) << "more than one interface: " << m[1];
  EXPECT_NE(t.find("add_peer_addresses: add udp/"), std::string::npos);
  static const std::regex peer_re(R"(add_peer_addresses: add udp/([0-9.]+))");
  for (auto it = std::sregex_iterator(t.begin(), t.end(), peer_re); it != std::sregex_iterator();
       ++it) {
    EXPECT_EQ((*it)[1], "127.0.0.1");
  }
}

INSTANTIATE_TEST_SUITE_P(Shipped, DdsLoopbackConfig,
                         ::testing::Values("loopback.xml", "loopback-noshm.xml"),
                         [](const auto& param_info) {
                           return std::string(param_info.index == 0 ? "loopback" : "noshm");
                         });

// The topics cross a veth pair into a second network namespace: the subscribers run there with
// a UDP configuration made from config/dds/network.example.xml naming the peer, the bridge and
// the core in this namespace.
TEST_F(DdsProcess, TopicsArriveInASecondNetworkNamespace) {
  const std::string ns = "drivesim-dds-" + std::to_string(::getpid());
  const std::string v0 = "dsv0-" + std::to_string(::getpid() % 100000);
  const std::string v1 = "dsv1-" + std::to_string(::getpid() % 100000);
  const Result add = sh("ip netns add " + ns, 20);
  if (add.status != 0)
    skip("cannot create a network namespace here (ip netns add: " + add.out + ")");
  struct Cleanup {  // always, whatever fails below
    std::string ns, v0;
    ~Cleanup() {
      // Only processes inside our own namespace are ended.
      sh("sh -c 'for p in $(ip netns pids " + ns + "); do kill -9 $p; done'", 10);
      sh("ip link del " + v0 + " 2>/dev/null", 10);
      sh("ip netns del " + ns, 10);
    }
  } cleanup{ns, v0};
  // 10.201.<n>.0/24 per test process, on the pair alone.
  const std::string net = "10.201." + std::to_string(::getpid() % 250) + ".";
  const std::string a = net + "1", b = net + "2";
  std::ofstream(dir_ / "veth.sh") << "set -e\nip link add " + v0 + " type veth peer name " + v1 +
                                         "\nip link set " + v1 + " netns " + ns + "\nip addr add " +
                                         a + "/24 dev " + v0 + "\nip link set " + v0 +
                                         " up\nip -n " + ns + " addr add " + b + "/24 dev " + v1 +
                                         "\nip -n " + ns + " link set " + v1 + " up\nip -n " + ns +
                                         " link set lo up\n";
  const Result setup = sh("sh " + (dir_ / "veth.sh").string(), 20);
  if (setup.status != 0) skip("cannot create a veth pair into the namespace: " + setup.out);
  // Each side's config: the shipped example with its own address and the peer's.
  const std::string example = slurp(kSrc + "/config/dds/network.example.xml");
  ASSERT_NE(example.find("10.10.0.1"), std::string::npos);
  auto make = [&](const std::string& self, const std::string& name) {
    std::string x = std::regex_replace(example, std::regex(R"(10\.10\.0\.1)"), "@SELF@");
    x = std::regex_replace(x, std::regex(R"(10\.10\.0\.2)"), "@PEER@");
    x = std::regex_replace(x, std::regex("@SELF@"), self);
    x = std::regex_replace(x, std::regex("@PEER@"), self == a ? b : a);
    std::ofstream(dir_ / name) << x;
    return (dir_ / name).string();
  };
  const std::string root_cfg = make(a, "root.xml"), ns_cfg = make(b, "ns.xml");
  const Run run = run_chain(root_cfg, 2, "ip netns exec " + ns + " ", ns_cfg, "events");
  expect_every_tick(run);
  const std::string events = slurp(dir_ / "extra.out");
  EXPECT_NE(events.find("kind=core-stopped"), std::string::npos)
      << events << slurp(dir_ / "extra.err");
  EXPECT_NE(run.r.out.find("extra=0"), std::string::npos) << run.r.out;
}

}  // namespace
