#pragma once
// Test support for the peers' DDS mode (drivesim-visual, -audio, -cab-emu, -console with
// --source dds): a live drivesim-core (optionally with drivesim-driver playing a scenario) whose
// state drivesim-bridge publishes, and the peer under test subscribing, as processes. The peer
// starts first, the bridge waits until the peer's readers matched, and only then does the core
// start: no fixed sleep decides whether the first ticks are seen. UDP on lo
// (config/dds/loopback-noshm.xml) by default, so iox-roudi is not needed; a domain of its own
// per test process, so parallel tests never see each other's topics. Network namespaces: a veth
// pair into a namespace of the test's own, always removed (skipped, 77, where it cannot be made).

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <regex>
#include <string>

#include "process.hpp"

namespace drivesim::test {

[[noreturn]] inline void skip_test(const std::string& why) {
  std::cerr << "SKIPPED: " << why << "\n";
  std::fflush(stderr);
  std::_Exit(77);
}

struct DdsChainRun {
  Result r;                  // the script's own lines: core=N bridge=N peer=N
  std::string peer_out;      // the peer's stdout
  std::string peer_err;      // the peer's stderr
  std::string bridge;        // the bridge's log
  std::string core;          // the core's log
  std::string driver;        // the driver's log ("" without one)
  std::string all() const {  // everything, for failure messages
    return r.out + "\n--- peer stdout:\n" + peer_out + "\n--- peer stderr:\n" + peer_err +
           "\n--- bridge:\n" + bridge + "\n--- core:\n" + core + "\n--- driver:\n" + driver;
  }
  int status(const std::string& who) const {  // "core", "bridge", "peer": -1 when not seen
    std::smatch m;
    if (std::regex_search(r.out, m, std::regex(who + "=(\\d+)"))) return std::stoi(m[1]);
    return -1;
  }
};

// What a test adds to the chain's script.
struct DdsChainExtras {
  std::string core_args;   // more options for drivesim-core (e.g. --scenario FILE)
  std::string after_core;  // shell lines run right after the core started (background them)
  std::string at_end;      // shell lines run after the core, bridge and peer have been waited for
};

class DdsChain {
 public:
  DdsChain(std::string bin, std::string src, const std::string& tag)
      : bin_(std::move(bin)), src_(std::move(src)) {
    const std::string t = "/tmp/drivesim-" + tag + "-XXXXXX";
    std::string buf = t;
    dir_ = mkdtemp(buf.data());
    instance_ = tag + std::to_string(::getpid());
    domain_ = 100 + static_cast<int>(::getpid() % 120);
    config_ = src_ + "/config/dds/loopback-noshm.xml";
  }
  ~DdsChain() {
    std::filesystem::remove_all(dir_);
    std::filesystem::remove("/dev/shm/drivesim." + instance_ + ".core");
  }
  DdsChain(const DdsChain&) = delete;
  DdsChain& operator=(const DdsChain&) = delete;

  const std::filesystem::path& dir() const { return dir_; }
  const std::string& instance() const { return instance_; }
  int domain() const { return domain_; }
  const std::string& config() const { return config_; }
  // Another configuration for the bridge and the peer (e.g. loopback.xml, shared memory).
  void set_config(const std::string& file) { config_ = file; }
  // The options a peer needs to subscribe to this chain (its own config file when given).
  std::string peer_dds_options(const std::string& config = "") const {
    return "--source dds --dds-config " + (config.empty() ? config_ : config) + " --dds-domain " +
           std::to_string(domain_);
  }

  // Runs: `peer` (a shell command, run from dir(): its stdout → peer.out, stderr → peer.err),
  // the bridge waiting for `subscribers` matched readers, then the core for `seconds` with the
  // shipped rig (and drivesim-driver playing `scenario` when not empty), and waits for all.
  // `bridge_config`: the bridge's configuration when it differs from the peer's (netns).
  DdsChainRun run(const std::string& peer, int subscribers, double seconds,
                  const std::string& scenario = "", const std::string& bridge_config = "",
                  const DdsChainExtras& extras = {}, int timeout_s = 150) {
    const std::string bcfg = bridge_config.empty() ? config_ : bridge_config;
    const std::string dom = " --dds-domain " + std::to_string(domain_);
    std::string cmd = "cd " + dir_.string() + "\n";
    cmd += peer + " > peer.out 2> peer.err & P=$!\n";
    cmd += bin_ + "/drivesim-bridge --instance " + instance_ + " --dds-config " + bcfg + dom +
           " --wait 30 --wait-subscribers " + std::to_string(subscribers) +
           " > bridge.log 2>&1 & B=$!\n";
    cmd +=
        "w=0; while ! grep -q 'subscribers matched' bridge.log 2>/dev/null && [ $w -lt 300 ]; "
        "do sleep 0.1; w=$((w+1)); done\n";
    cmd += bin_ + "/drivesim-core --config " + src_ + "/config/rig.toml --instance " + instance_ +
           " --duration " + std::to_string(seconds) + " " + extras.core_args +
           " > core.log 2>&1 & C=$!\n";
    cmd += extras.after_core + "\n";
    if (!scenario.empty()) {
      cmd += bin_ + "/drivesim-driver -q --instance " + instance_ + " " + scenario +
             " > driver.log 2>&1 &\n";
    }
    cmd += "wait $C; echo core=$?; wait $B; echo bridge=$?; wait $P; echo peer=$?\n";
    cmd += extras.at_end + "\n";
    std::ofstream(dir_ / "run.sh") << cmd;
    DdsChainRun run;
    run.r = sh("bash " + (dir_ / "run.sh").string(), timeout_s);
    run.peer_out = slurp(dir_ / "peer.out");
    run.peer_err = slurp(dir_ / "peer.err");
    run.bridge = slurp(dir_ / "bridge.log");
    run.core = slurp(dir_ / "core.log");
    run.driver = slurp(dir_ / "driver.log");
    return run;
  }

 private:
  std::string bin_, src_;
  std::filesystem::path dir_;
  std::string instance_;
  int domain_ = 0;
  std::string config_;
};

// A second network namespace joined to this one by a veth pair, on 10.202.<n>.0/24, with a
// Cyclone configuration for each side made from config/dds/network.example.xml naming its own
// address and the peer's. Skips (77) when the namespace or the pair cannot be made; always
// removes both, ending only the processes inside its own namespace.
class VethNamespace {
 public:
  VethNamespace(const std::string& src, const std::filesystem::path& dir) {
    const std::string id = std::to_string(::getpid());
    ns_ = "drivesim-peer-" + id;
    v0_ = "dpv0-" + std::to_string(::getpid() % 100000);
    v1_ = "dpv1-" + std::to_string(::getpid() % 100000);
    const Result add = sh("ip netns add " + ns_, 20);
    if (add.status != 0)
      skip_test("cannot create a network namespace here (ip netns add: " + add.out + ")");
    made_ = true;
    const std::string net = "10.202." + std::to_string(::getpid() % 250) + ".";
    root_addr_ = net + "1";
    ns_addr_ = net + "2";
    std::ofstream(dir / "veth.sh")
        << "set -e\nip link add " + v0_ + " type veth peer name " + v1_ + "\nip link set " + v1_ +
               " netns " + ns_ + "\nip addr add " + root_addr_ + "/24 dev " + v0_ +
               "\nip link set " + v0_ + " up\nip -n " + ns_ + " addr add " + ns_addr_ + "/24 dev " +
               v1_ + "\nip -n " + ns_ + " link set " + v1_ + " up\nip -n " + ns_ +
               " link set lo up\n";
    const Result setup = sh("sh " + (dir / "veth.sh").string(), 20);
    if (setup.status != 0) {
      cleanup();
      skip_test("cannot create a veth pair into the namespace: " + setup.out);
    }
    const std::string example = slurp(src + "/config/dds/network.example.xml");
    if (example.find("10.10.0.1") == std::string::npos ||
        example.find("10.10.0.2") == std::string::npos)
      throw std::runtime_error("network.example.xml no longer names 10.10.0.1 and 10.10.0.2");
    auto make = [&](const std::string& self, const std::string& peer, const std::string& name) {
      std::string x = std::regex_replace(example, std::regex(R"(10\.10\.0\.1)"), "@SELF@");
      x = std::regex_replace(x, std::regex(R"(10\.10\.0\.2)"), "@PEER@");
      x = std::regex_replace(x, std::regex("@SELF@"), self);
      x = std::regex_replace(x, std::regex("@PEER@"), peer);
      std::ofstream(dir / name) << x;
      return (dir / name).string();
    };
    root_config_ = make(root_addr_, ns_addr_, "root.xml");
    ns_config_ = make(ns_addr_, root_addr_, "ns.xml");
  }
  ~VethNamespace() { cleanup(); }
  VethNamespace(const VethNamespace&) = delete;
  VethNamespace& operator=(const VethNamespace&) = delete;

  std::string exec_prefix() const { return "ip netns exec " + ns_ + " "; }
  const std::string& root_config() const { return root_config_; }
  const std::string& ns_config() const { return ns_config_; }
  const std::string& name() const { return ns_; }

 private:
  void cleanup() {
    if (!made_) return;
    made_ = false;
    sh("sh -c 'for p in $(ip netns pids " + ns_ + "); do kill -9 $p; done'", 10);
    sh("ip link del " + v0_ + " 2>/dev/null", 10);
    sh("ip netns del " + ns_, 10);
  }
  bool made_ = false;
  std::string ns_, v0_, v1_, root_addr_, ns_addr_, root_config_, ns_config_;
};

}  // namespace drivesim::test
