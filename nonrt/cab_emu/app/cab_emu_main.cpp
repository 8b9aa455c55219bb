// drivesim-cab-emu: the driver cab's microcontroller in software, on a pseudo-terminal (or a
// given port), driven by a scenario's driver. (Non-real-time process; docs/cab.md.)

#include <fcntl.h>
#include <getopt.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <limits>
#include <optional>
#include <random>
#include <string>

#include "drivesim/cab/cab_file.hpp"
#include "drivesim/cab_emu/emulator.hpp"
#include "drivesim/cab_emu/round_trip.hpp"
#include "drivesim/config/reader.hpp"
#include "drivesim/config/rig.hpp"
#include "drivesim/dds/state_source.hpp"
#include "drivesim/driver/scenario.hpp"
#include "drivesim/driver/virtual_driver.hpp"
#include "drivesim/nonrt/core_attach.hpp"
#include "drivesim/rt/clock.hpp"
#include "drivesim/serial/cab_link.hpp"
#include "drivesim/serial/pty_master.hpp"
#include "drivesim/version.hpp"

namespace {

using namespace drivesim;

constexpr const char* kUsage = R"(usage: drivesim-cab-emu [options] CAB_FILE SCENARIO

The driver cab's microcontroller in software (docs/cab.md): speaks the cab protocol
(docs/protocols/cab.md) at the cab's rates (CabInputs at [emulator] cycle_hz, CabStatus at
status_hz), models the encoders (the calibration of CAB_FILE inverted: one count of resolution,
seeded noise), the steering motor and the wheel's inertia and friction under the commanded
torque, and the driver's hands, and takes the driver from SCENARIO's [driver]: the script
(kind = "script"), or the closed-loop virtual driver (kind = "virtual"), which needs the vehicle
state: with --instance it reads it from that core's vehicle-state seqlock in shared memory (the
same machine as drivesim-core), with --source dds from the drivesim_VehicleState topic that
drivesim-bridge publishes (any machine on the DDS network).

By default it creates a pseudo-terminal and prints the path of its slave end on stdout (one
line); drivesim-cab opens that path with the termios backend. Killing the emulator is the cable
pulled: the host sees a hang-up. It ends with the scenario (or loops), after --duration, or on
SIGINT/SIGTERM.

options:
      --link PATH       also make PATH a symlink to the pty (replaced if it is a symlink; removed
                        on exit), a stable name for drivesim-cab --port across restarts; it
                        points at /proc/PID/fd/N, so it dies with the emulator, even killed -9
      --port PATH       use this serial port instead of a pty (a real cable to a host)
      --backend NAME    termios (default) | libserialport, for --port
      --baud N          line rate for --port (default: CAB_FILE's [link] baud)
      --instance NAME   read the vehicle state from this core (needed for kind = "virtual",
                        unless --source dds)
      --wait S          wait up to S seconds for that core (default: 10)
      --source shm|dds  where the vehicle state comes from: shm (default, with --instance) or
                        dds (the bridge's topic; the core counts as stopped when its RigStatus
                        says so or no state arrived for 1 s)
      --dds-config FILE --source dds: Cyclone DDS configuration (default:
                        config/dds/loopback.xml, shared memory through iox-roudi;
                        loopback-noshm.xml: UDP only)
      --dds-domain N    --source dds: DDS domain id 0 … 230 (default: 0)
      --start-at S      start the script S seconds in (default: 0)
      --duration S      stop after S seconds (default: the scenario's duration_s)
      --loop            start the scenario again when it ends, until signalled
      --noise X         scale the encoders' noise of CAB_FILE by X (0: none; default 1)
      --seed N          the noise's seed instead of [emulator.encoders] seed
      --hands-off       nobody holds the wheel: only the motor moves it
      --garbage-every N line noise for tests: after every Nth cycle write 1 … 48 random bytes
                        (zeros included) and a corrupted copy of the last frame (seeded by
                        --seed); the host must resynchronise without losing a good frame
  -v, --verbose         a status line every second (wheel, motor, instruments received)
  -q, --quiet           only errors (the pty path is still printed)
  -h, --help            this text
      --version         print the version

exit status: 0 done; 1 the pty or port could not be opened or the core not attached; 2 usage,
cab-file or scenario error.
)";

[[noreturn]] void usage_error(const std::string& m) {
  std::cerr << "drivesim-cab-emu: " << m << "\n(see drivesim-cab-emu --help)\n";
  std::exit(2);
}

double parse_number(const char* opt, const char* v, double min) {
  char* end = nullptr;
  const double s = std::strtod(v, &end);
  if (end == v || *end || !std::isfinite(s) || s < min)
    usage_error(std::string(opt) + ": '" + v + "' is not a number ≥ " +
                std::to_string(static_cast<int>(min)));
  return s;
}

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }

std::uint16_t rx_errors(const protocol::CabLinkCounters& c) {
  return static_cast<std::uint16_t>((c.framing_errors + c.crc_errors + c.version_mismatches +
                                     c.unknown_types + c.length_errors + c.range_errors) &
                                    0xFFFFu);
}

}  // namespace

int main(int argc, char** argv) {
  enum {
    kLink = 256,
    kPort,
    kBackend,
    kBaud,
    kInstance,
    kWait,
    kStartAt,
    kDuration,
    kLoop,
    kNoise,
    kSeed,
    kHandsOff,
    kGarbage,
    kSource,
    kDdsConfig,
    kDdsDomain,
    kVersionOpt
  };
  static const option longopts[] = {{"link", required_argument, nullptr, kLink},
                                    {"port", required_argument, nullptr, kPort},
                                    {"backend", required_argument, nullptr, kBackend},
                                    {"baud", required_argument, nullptr, kBaud},
                                    {"instance", required_argument, nullptr, kInstance},
                                    {"wait", required_argument, nullptr, kWait},
                                    {"start-at", required_argument, nullptr, kStartAt},
                                    {"duration", required_argument, nullptr, kDuration},
                                    {"loop", no_argument, nullptr, kLoop},
                                    {"noise", required_argument, nullptr, kNoise},
                                    {"seed", required_argument, nullptr, kSeed},
                                    {"hands-off", no_argument, nullptr, kHandsOff},
                                    {"garbage-every", required_argument, nullptr, kGarbage},
                                    {"source", required_argument, nullptr, kSource},
                                    {"dds-config", required_argument, nullptr, kDdsConfig},
                                    {"dds-domain", required_argument, nullptr, kDdsDomain},
                                    {"verbose", no_argument, nullptr, 'v'},
                                    {"quiet", no_argument, nullptr, 'q'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, kVersionOpt},
                                    {nullptr, 0, nullptr, 0}};
  std::optional<std::string> link_path, port_path, instance;
  serial::Backend backend = serial::Backend::kTermios;
  std::optional<int> baud;
  double wait_s = 10, start_at = 0, duration_s = 0, noise_scale = 1;
  std::optional<std::uint64_t> seed;
  std::uint64_t garbage_every = 0;
  bool loop = false, hands_on = true, verbose = false, quiet = false;
  dds::StateSourceChoice source;
  bool dds_option = false;
  opterr = 0;
  int c;
  while ((c = getopt_long(argc, argv, ":vqh", longopts, nullptr)) != -1) {
    switch (c) {
      case kLink:
        link_path = optarg;
        if (link_path->empty()) usage_error("--link: empty path");
        break;
      case kPort:
        port_path = optarg;
        if (port_path->empty()) usage_error("--port: empty path");
        break;
      case kBackend:
        if (std::strcmp(optarg, "termios") == 0)
          backend = serial::Backend::kTermios;
        else if (std::strcmp(optarg, "libserialport") == 0)
          backend = serial::Backend::kLibserialport;
        else
          usage_error(std::string("--backend: '") + optarg + "' is not termios or libserialport");
        break;
      case kBaud: {
        const double b = parse_number("--baud", optarg, 1);
        if (b != std::floor(b) || b > 4'000'000)
          usage_error(std::string("--baud: '") + optarg + "' is not a line rate");
        baud = static_cast<int>(b);
        break;
      }
      case kInstance:
        instance = optarg;
        if (!config::valid_instance_name(*instance))
          usage_error("--instance: invalid name '" + *instance +
                      "' (letters, digits, _ and -, at most 32)");
        break;
      case kWait:
        wait_s = parse_number("--wait", optarg, 0);
        break;
      case kSource: {
        const auto k = dds::parse_state_source_kind(optarg);
        if (!k) usage_error(std::string("--source: '") + optarg + "' is not shm or dds");
        source.kind = *k;
        break;
      }
      case kDdsConfig:
        source.dds_config = optarg;
        dds_option = true;
        break;
      case kDdsDomain: {
        const auto d = dds::parse_dds_domain(optarg);
        if (!d)
          usage_error(std::string("--dds-domain: '") + optarg + "' is not a domain id 0 … 230");
        source.dds_domain = *d;
        dds_option = true;
        break;
      }
      case kStartAt:
        start_at = parse_number("--start-at", optarg, 0);
        break;
      case kDuration:
        duration_s = parse_number("--duration", optarg, 0);
        break;
      case kLoop:
        loop = true;
        break;
      case kNoise:
        noise_scale = parse_number("--noise", optarg, 0);
        break;
      case kSeed: {
        const double s = parse_number("--seed", optarg, 0);
        if (s != std::floor(s) || s > 9e15)
          usage_error(std::string("--seed: '") + optarg + "' is not a whole number");
        seed = static_cast<std::uint64_t>(s);
        break;
      }
      case kGarbage: {
        const double n = parse_number("--garbage-every", optarg, 1);
        if (n != std::floor(n) || n > 1e9)
          usage_error(std::string("--garbage-every: '") + optarg + "' is not a whole number ≥ 1");
        garbage_every = static_cast<std::uint64_t>(n);
        break;
      }
      case kHandsOff:
        hands_on = false;
        break;
      case 'v':
        verbose = true;
        break;
      case 'q':
        quiet = true;
        break;
      case 'h':
        std::cout << kUsage;
        return 0;
      case kVersionOpt:
        std::cout << "drivesim-cab-emu " << drivesim::kVersion << "\n";
        return 0;
      case ':':
        usage_error(std::string("option ") + argv[optind - 1] + " needs a value");
      default:
        usage_error(std::string("unknown option ") + argv[optind - 1]);
    }
  }
  if (optind != argc - 2) usage_error("expected CAB_FILE and SCENARIO");
  if (link_path && port_path)
    usage_error("--link names the pty this program creates; with --port there is none");
  if (quiet) verbose = false;

  cab::CabFile cf;
  cab_emu::EmulatorSettings es;
  driver::Scenario sc;
  try {
    cf = cab::load_cab_file(argv[optind]);
    es = cab_emu::load_emulator_settings(argv[optind]);
  } catch (const config::ConfigError& e) {
    std::cerr << "drivesim-cab-emu: cab file refused: " << e.what() << "\n";
    return 2;
  }
  try {
    sc = driver::load_scenario(argv[optind + 1]);
  } catch (const config::ConfigError& e) {
    std::cerr << "drivesim-cab-emu: scenario refused: " << e.what() << "\n";
    return 2;
  }
  es.noise.steering_counts *= noise_scale;
  es.noise.pedal_counts *= noise_scale;
  if (seed) es.noise.seed = *seed;
  const bool use_dds = source.kind == dds::StateSourceKind::kDds;
  if (dds_option && !use_dds) usage_error("--dds-config and --dds-domain are for --source dds");
  if (use_dds && instance) usage_error("--instance names a core's segment: not with --source dds");
  if (sc.closed_loop() && !instance && !use_dds)
    usage_error("scenario '" + sc.name +
                "' has a virtual (closed-loop) driver: it needs the vehicle "
                "state, --instance NAME of the core on this machine or --source dds");
  if (duration_s == 0) duration_s = sc.duration_s - start_at;
  if (duration_s <= 0 && !loop) usage_error("--start-at is past the scenario's end");

  std::unique_ptr<dds::VehicleStateSource> state_src;  // the vehicle state, when there is one
  if (instance || use_dds) {
    source.instance = instance.value_or("default");
    source.wait_s = wait_s;
    try {
      state_src = dds::make_state_source(source, !quiet);
    } catch (const std::exception& e) {
      std::cerr << "drivesim-cab-emu: " << e.what() << "\n";
      return 1;
    }
    if (!quiet)
      std::cerr << "drivesim-cab-emu: vehicle state from " << state_src->describe() << "\n";
  }
  dds::StateSample state;         // the newest read; kept while a read is busy
  std::uint64_t state_reads = 0;  // reads that gave a state

  // The port: a new pty (the default), or a given one.
  std::unique_ptr<serial::Port> port;
  int link_fd = -1;  // our descriptor of the pty slave that --link points at
  serial::PortSettings ps = cf.link.port;
  if (port_path) {
    ps.path = *port_path;
    if (baud) ps.baud = *baud;
    port = serial::make_port(backend);
  } else {
    auto pty = std::make_unique<serial::PtyMaster>();
    std::string err;
    if (!pty->create(&err)) {
      std::cerr << "drivesim-cab-emu: cannot create a pseudo-terminal: " << err << "\n";
      return 1;
    }
    ps.path = pty->slave_path();
    if (link_path) {
      struct stat st {};
      if (::lstat(link_path->c_str(), &st) == 0) {
        if (!S_ISLNK(st.st_mode)) {
          std::cerr << "drivesim-cab-emu: --link " << *link_path
                    << " exists and is not a symlink; not replacing it\n";
          return 1;
        }
        ::unlink(link_path->c_str());
      }
      // The link points at this process's own descriptor of the pty (/proc/PID/fd/N, which opens
      // the same /dev/pts/N), not at /dev/pts/N: it dies with the emulator, even killed -9, and
      // never leads a reconnecting host to a pty the kernel has since given to someone else.
      link_fd = ::open(ps.path.c_str(), O_RDWR | O_NOCTTY | O_CLOEXEC);
      const std::string target =
          link_fd >= 0 ? "/proc/" + std::to_string(::getpid()) + "/fd/" + std::to_string(link_fd)
                       : ps.path;
      if (::symlink(target.c_str(), link_path->c_str()) != 0) {
        std::cerr << "drivesim-cab-emu: --link " << *link_path << ": symlink to " << target
                  << " failed: " << std::strerror(errno) << "\n";
        return 1;
      }
    }
    std::cout << ps.path << std::endl;
    port = std::move(pty);
  }
  rt::RealtimeClock clock;
  serial::CabLink link(std::move(port), ps);
  {
    std::string err;
    if (!link.open(clock.now(), &err)) {
      std::cerr << "drivesim-cab-emu: " << err << "\n";
      return 1;
    }
  }
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  signal(SIGPIPE, SIG_IGN);

  if (!quiet)
    std::cerr << "drivesim-cab-emu: cab on " << ps.path
              << (link_path ? " (" + *link_path + ")" : "") << ", driver '" << sc.name << "' ("
              << (sc.closed_loop() ? "virtual" : "script") << "), from t = " << start_at << " s\n";

  cab_emu::CabFirmware fw(es, cf.calibration);
  driver::ScenarioDriver drv(sc);
  const auto cycle_ns = static_cast<std::int64_t>(std::llround(1e9 / es.cycle_hz));
  const auto status_ns = static_cast<std::int64_t>(std::llround(1e9 / es.status_hz));
  constexpr std::int64_t kWriteTimeout = 200'000;  // short: nobody may be reading the pty
  std::int64_t start = clock.now();
  std::int64_t next = start, next_status = start, next_report = start + 1'000'000'000, last = start;
  std::uint64_t cycles = 0;
  int rc = 0;
  cab_emu::RoundTrip round_trip;
  std::mt19937_64 noise_rng(es.noise.seed + 1);
  std::uint64_t garbage_bursts = 0;
  const auto on_frame = [&](const protocol::CabFrame& f) {
    const std::int64_t t_rx = clock.now();
    fw.on_frame(f, t_rx);
    if (const auto* tq = std::get_if<protocol::TorqueCommand>(&f.message))
      round_trip.echoed(tq->echo_seq, t_rx);
  };
  while (!g_stop.load()) {
    const std::int64_t now = clock.now();
    double t = static_cast<double>(now - start) * 1e-9;
    if (t >= duration_s) {
      if (!loop) break;
      start = now;
      t = 0;
    }
    const serial::LinkEvent ev = link.service(now, 0, on_frame);
    if (ev == serial::LinkEvent::kDisconnected || ev == serial::LinkEvent::kReconnectFailed) {
      if (!link.connected() && !port_path) {
        std::cerr << "drivesim-cab-emu: the pty went away\n";
        rc = 1;
        break;
      }
    }
    if (state_src && state_src->latest(state) == shm::ReadStatus::kOk) ++state_reads;
    const shm::DriverInput want = drv.sample(start_at + t, driver::observe(state.state));
    const protocol::CabInputs in =
        fw.cycle(want, hands_on, now, static_cast<double>(now - last) * 1e-9);
    last = now;
    ++cycles;
    if (link.connected()) {
      if (link.send(in, kWriteTimeout) == serial::IoStatus::kOk)
        round_trip.sent(link.last_tx_seq(), clock.now());
      if (garbage_every > 0 && cycles % garbage_every == 0) {
        // Noise on the line between frames, then a frame with one byte flipped: the host's
        // decoder drops both (framing / CRC) and the next good frame follows without a gap.
        std::uint8_t junk[48 + protocol::kCabMaxFrameBytes];
        const auto n = static_cast<std::size_t>(1 + noise_rng() % 48);
        for (std::size_t i = 0; i < n; ++i)
          junk[i] = static_cast<std::uint8_t>(noise_rng() % 4 == 0 ? 0 : noise_rng());
        std::uint8_t frame[protocol::kCabMaxFrameBytes];
        const std::size_t f = protocol::encode_cab_frame(in, link.last_tx_seq(), frame);
        if (f > 4) {
          frame[2 + noise_rng() % (f - 4)] ^= static_cast<std::uint8_t>(1u << (noise_rng() % 8));
          std::memcpy(junk + n, frame, f);
        }
        link.port().write({junk, n + f}, kWriteTimeout);
        ++garbage_bursts;
      }
      if (now >= next_status) {
        link.send(fw.status(now, rx_errors(link.rx_counters())), kWriteTimeout);
        next_status += status_ns;
        if (next_status < now) next_status = now + status_ns;
      }
    }
    if (verbose && now >= next_report) {
      next_report += 1'000'000'000;
      const auto& h = fw.host();
      std::cerr << "drivesim-cab-emu: t=" << start_at + t << " s, wheel " << fw.wheel().angle_rad
                << " rad (driver " << want.steering_wheel_angle_rad << "), motor "
                << fw.wheel().motor_nm << " N·m" << (fw.host_timeout() ? " (host timeout)" : "")
                << ", torque frames " << h.torque_frames << ", instruments " << h.instrument_frames
                << " (speed " << h.instruments.speed_mps_x100 / 100.0 << " m/s, lamps 0x"
                << std::hex << h.instruments.lamps << std::dec << ")\n";
    }
    if (state_src && cycles % 100 == 0 && sc.closed_loop() && !state_src->alive()) {
      std::cerr << "drivesim-cab-emu: the core stopped; exiting\n";
      break;
    }
    next += cycle_ns;
    if (next < clock.now()) next = clock.now();  // late: skip, do not burst
    // Until the next cycle: take the host's frames as they arrive (timely echoes, no backlog).
    for (std::int64_t tw = clock.now(); tw < next && link.connected(); tw = clock.now())
      link.service(tw, next - tw, on_frame);
    clock.sleep_until(next);
  }
  const auto& st = link.stats();
  if (!quiet)
    std::cerr << "drivesim-cab-emu: done: " << cycles << " cycles, " << st.tx_frames
              << " frames sent (" << st.tx_failed << " not taken), " << fw.host().torque_frames
              << " torque and " << fw.host().instrument_frames << " instrument frames received, "
              << link.rx_counters().framing_errors + link.rx_counters().crc_errors
              << " bad frame(s)\n";
  if (!quiet && state_src)
    std::cerr << "drivesim-cab-emu: vehicle state: " << state_reads
              << " reads with a state, newest tick " << state.state.tick << ", its age at the end "
              << 1e3 * (dds::monotonic_now_s() - state.stamp_s) << " ms\n";
  if (!quiet && garbage_bursts > 0)
    std::cerr << "drivesim-cab-emu: " << garbage_bursts << " garbage burst(s) injected\n";
  if (!quiet && fw.host().torque_frames > 0)
    std::cerr << "drivesim-cab-emu: torque commands: largest " << fw.host().max_abs_torque_nm
              << " N·m, last " << fw.host().torque_nm << " N·m (motor "
              << (fw.host().enable ? "enabled" : "disabled") << ")\n";
  if (!quiet && round_trip.count() > 0)
    std::cerr << "drivesim-cab-emu: link round trip (CabInputs sent → its echo_seq in a "
                 "TorqueCommand received): p50 "
              << round_trip.percentile_us(0.5) << " µs, p99 " << round_trip.percentile_us(0.99)
              << " µs, max " << round_trip.max_us() << " µs over " << round_trip.count()
              << " echoes\n";
  link.port().close();
  if (link_path) ::unlink(link_path->c_str());
  if (link_fd >= 0) ::close(link_fd);
  return rc;
}
