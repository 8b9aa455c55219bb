// drivesim-cab: the host's end of the cab link. Decodes the cab's frames into the core's
// driver-input ring and sends back the steering reaction torque (limited) and the instrument
// panel. (Non-real-time process; docs/cab.md.)

#include <getopt.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <optional>
#include <string>

#include "drivesim/cab/cab_file.hpp"
#include "drivesim/cab/host.hpp"
#include "drivesim/config/reader.hpp"
#include "drivesim/config/rig.hpp"
#include "drivesim/nonrt/core_attach.hpp"
#include "drivesim/rt/clock.hpp"
#include "drivesim/serial/cab_link.hpp"
#include "drivesim/version.hpp"

namespace {

using namespace drivesim;

constexpr const char* kUsage = R"(usage: drivesim-cab [options] CAB_FILE

The host's end of the driver cab's serial link (docs/cab.md, protocol in docs/protocols/cab.md).
Opens the port of CAB_FILE's [link] table, decodes the cab's frames, calibrates the encoder
counts with its [calibration] tables and pushes them into a running drivesim-core's driver-input
ring; sends back, at the [host] rates, the steering reaction torque (the core's
steering_torque_nm, limited in torque and slew by [host.torque]) and the instrument panel, and
the pedal feel of [host.pedal_feel] (if given) on connect and at 1 Hz.

When the cable is pulled it retries the port (100 ms doubling to 2 s) and sends nothing into the
ring meanwhile: the core times the input out (io.driver_input_timeout_ms) and applies safe inputs
(no throttle, brake at io.safe_brake). When the core stops, dies or its state goes stale for
[host.torque] stale_state_ms, the torque ramps to zero at ramp_down_nm_per_s and the motor is
disabled. It exits when the core stops, after --duration, or on SIGINT/SIGTERM (torque ramped
to zero first).

options:
      --instance NAME    core instance to attach to (default: default)
      --wait S           wait up to S seconds for the core to appear (default: 10)
      --port PATH        the port, instead of [link] port (e.g. the pty drivesim-cab-emu made)
      --backend NAME     termios | libserialport, instead of [link] backend (a pseudo-terminal
                         needs termios; libserialport cannot open one)
      --duration S       stop after S seconds (default: run until the core stops)
      --no-torque        keep the steering motor disabled (torque commands with enable = 0)
  -v, --verbose          a status line every second
  -q, --quiet            only errors
  -h, --help             this text
      --version          print the version

exit status: 0 stopped cleanly (the core stopped, --duration, a signal); 1 could not attach to
the core, its input ring has another producer, or the core died; 2 usage or cab-file error.
)";

[[noreturn]] void usage_error(const std::string& m) {
  std::cerr << "drivesim-cab: " << m << "\n(see drivesim-cab --help)\n";
  std::exit(2);
}

double parse_seconds(const char* opt, const char* v) {
  char* end = nullptr;
  const double s = std::strtod(v, &end);
  if (end == v || *end || !(s >= 0) || !std::isfinite(s))
    usage_error(std::string(opt) + ": '" + v + "' is not a number of seconds");
  return s;
}

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }

std::uint64_t rx_errors(const protocol::CabLinkCounters& c) {
  return c.framing_errors + c.crc_errors + c.version_mismatches + c.unknown_types +
         c.length_errors + c.range_errors;
}

}  // namespace

int main(int argc, char** argv) {
  enum { kInstance = 256, kWait, kPort, kBackend, kDuration, kNoTorque, kVersionOpt };
  static const option longopts[] = {{"instance", required_argument, nullptr, kInstance},
                                    {"wait", required_argument, nullptr, kWait},
                                    {"port", required_argument, nullptr, kPort},
                                    {"backend", required_argument, nullptr, kBackend},
                                    {"duration", required_argument, nullptr, kDuration},
                                    {"no-torque", no_argument, nullptr, kNoTorque},
                                    {"verbose", no_argument, nullptr, 'v'},
                                    {"quiet", no_argument, nullptr, 'q'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, kVersionOpt},
                                    {nullptr, 0, nullptr, 0}};
  std::string instance = "default";
  double wait_s = 10, duration_s = 0;
  std::optional<std::string> port_override;
  std::optional<serial::Backend> backend_override;
  bool quiet = false, verbose = false, no_torque = false;
  opterr = 0;
  int c;
  while ((c = getopt_long(argc, argv, ":vqh", longopts, nullptr)) != -1) {
    switch (c) {
      case kInstance:
        instance = optarg;
        if (!config::valid_instance_name(instance))
          usage_error("--instance: invalid name '" + instance +
                      "' (letters, digits, _ and -, at most 32)");
        break;
      case kWait:
        wait_s = parse_seconds("--wait", optarg);
        break;
      case kPort:
        port_override = optarg;
        if (port_override->empty()) usage_error("--port: empty path");
        break;
      case kBackend:
        if (std::strcmp(optarg, "termios") == 0)
          backend_override = serial::Backend::kTermios;
        else if (std::strcmp(optarg, "libserialport") == 0)
          backend_override = serial::Backend::kLibserialport;
        else
          usage_error(std::string("--backend: '") + optarg + "' is not termios or libserialport");
        break;
      case kDuration:
        duration_s = parse_seconds("--duration", optarg);
        break;
      case kNoTorque:
        no_torque = true;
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
        std::cout << "drivesim-cab " << drivesim::kVersion << "\n";
        return 0;
      case ':':
        usage_error(std::string("option ") + argv[optind - 1] + " needs a value");
      default:
        usage_error(std::string("unknown option ") + argv[optind - 1]);
    }
  }
  if (optind != argc - 1) usage_error("expected exactly one CAB_FILE");
  if (quiet) verbose = false;

  cab::CabFile cf;
  try {
    cf = cab::load_cab_file(argv[optind]);
  } catch (const config::ConfigError& e) {
    std::cerr << "drivesim-cab: cab file refused: " << e.what() << "\n";
    return 2;
  }
  if (port_override) cf.link.port.path = *port_override;
  if (backend_override) cf.link.backend = *backend_override;

  std::optional<shm::Segment> seg;
  try {
    seg.emplace(nonrt::attach_core(instance, wait_s, !quiet));
  } catch (const shm::SegmentError& e) {
    std::cerr << "drivesim-cab: " << e.what() << "\n";
    return 1;
  }
  auto& cs = seg->as<shm::CoreSegment>();
  const auto pid = static_cast<std::int32_t>(::getpid());
  if (!cs.driver_input.try_claim_producer(pid)) {
    std::cerr << "drivesim-cab: the core's driver-input ring already has a live producer (pid "
              << cs.driver_input.producer_pid() << ": a drivesim-driver or another drivesim-cab)\n";
    return 1;
  }
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  signal(SIGPIPE, SIG_IGN);

  rt::RealtimeClock clock;
  serial::CabLink link(serial::make_port(cf.link.backend), cf.link.port);
  const std::string port_name = cf.link.port.path + " (" + serial::to_string(cf.link.backend) + ")";
  {
    std::string err;
    if (link.open(clock.now(), &err)) {
      if (!quiet) std::cerr << "drivesim-cab: cab link up on " << port_name << "\n";
    } else {
      std::cerr << "drivesim-cab: cab link down: " << err
                << "; retrying (the core gets no input "
                   "meanwhile and applies safe inputs)\n";
    }
  }

  shm::RingProducer<shm::DriverInput, 256> ring(cs.driver_input);
  const cab::HostSettings& host = cf.host;
  cab::TorqueLimiter limiter(host.torque);
  cab::StateWatch watch(static_cast<std::int64_t>(host.torque.stale_state_ms * 1e6));
  const auto torque_period = static_cast<std::int64_t>(std::llround(1e9 / host.torque_rate_hz));
  const auto instr_period = static_cast<std::int64_t>(std::llround(1e9 / host.instruments_rate_hz));
  const auto status_timeout = static_cast<std::int64_t>(host.status_timeout_ms * 1e6);
  constexpr std::int64_t kWriteTimeout = 500'000;  // a frame is ≤ 0.4 ms at 921.6 kbit/s

  if (!quiet)
    std::cerr << "drivesim-cab: feeding instance '" << instance << "'; torque ≤ "
              << host.torque.max_nm << " N·m, slew " << host.torque.slew_nm_per_s
              << " N·m/s, safe ramp " << host.torque.ramp_down_nm_per_s << " N·m/s"
              << (no_torque ? " (motor disabled: --no-torque)" : "") << "\n";

  const std::int64_t start = clock.now();
  std::int64_t next_torque = start, next_instr = start, next_core_check = start, next_feel = start,
               next_report = start + 1'000'000'000;
  std::int64_t last_limiter = start, last_status = start;
  std::uint64_t seq = 0;
  std::uint16_t echo_seq = 0;
  std::uint8_t selector = protocol::kCabGearPark;
  std::uint16_t buttons = 0, cab_faults = 0;
  bool have_status = false, status_missing_said = false;
  bool core_alive = true, stopping = false, core_died = false;
  std::uint64_t reported_rx_errors = 0;
  shm::VehicleState vs{};
  bool new_input = false, stale_said = false;
  std::int64_t stop_at = -1;         // when stopping began
  std::uint64_t clamped_inputs = 0;  // inputs with a sensor outside its table, this second
  std::uint8_t clamped_bits = 0;
  std::int64_t last_torque_sent = start - torque_period;

  const auto on_frame = [&](const protocol::CabFrame& f) {
    if (const auto* in = std::get_if<protocol::CabInputs>(&f.message)) {
      std::uint8_t clamped = 0;
      // source_time_ns = the frame's arrival (CLOCK_MONOTONIC, taken as it is decoded, right
      // after the read that completed it): where the end-to-end latency drivesim-daq measures
      // (cab frame → valve frames on the bus) starts.
      ring.push(cab::to_driver_input(*in, cf.calibration, ++seq, clock.now(), &clamped));
      if (clamped) {
        ++clamped_inputs;
        clamped_bits |= clamped;
      }
      echo_seq = f.seq;
      new_input = true;
      selector = in->gear;
      buttons = in->buttons;
    } else if (const auto* st = std::get_if<protocol::CabStatus>(&f.message)) {
      last_status = clock.now();
      if (!have_status || st->faults != cab_faults) {
        if (!quiet && (st->faults != 0 || have_status))
          std::cerr << "drivesim-cab: cab faults 0x" << std::hex << st->faults << std::dec
                    << " (firmware " << st->firmware_version << ")\n";
        cab_faults = st->faults;
      }
      have_status = true;
      status_missing_said = false;
    }
  };

  for (;;) {
    std::int64_t now = clock.now();
    if (g_stop.load() && !stopping) {
      stopping = true;
      if (!quiet) std::cerr << "drivesim-cab: signalled; ramping the torque to zero\n";
    }
    if (duration_s > 0 && !stopping && now - start >= static_cast<std::int64_t>(duration_s * 1e9)) {
      stopping = true;
      if (!quiet) std::cerr << "drivesim-cab: --duration reached; ramping the torque to zero\n";
    }
    if (stopping && stop_at < 0) stop_at = now;
    // Stop once the torque is at zero (or cannot be sent), at most 3 s after the stop began.
    if (stopping && (!limiter.enabled() || !link.connected() || now - stop_at > 3'000'000'000LL))
      break;

    if (link.connected()) {
      const std::int64_t wait =
          std::clamp<std::int64_t>(std::min(next_torque, next_instr) - now, 0, 2'000'000);
      const serial::LinkEvent ev = link.service(now, wait, on_frame);
      if (ev == serial::LinkEvent::kDisconnected) {
        std::cerr << "drivesim-cab: cab link lost on " << port_name
                  << ": no input to the core (safe inputs after io.driver_input_timeout_ms); "
                     "retrying\n";
        have_status = false;
      }
    } else {
      const serial::LinkEvent ev = link.service(now, 0, on_frame);
      if (ev == serial::LinkEvent::kConnected) {
        if (!quiet) std::cerr << "drivesim-cab: cab link up on " << port_name << "\n";
        last_status = clock.now();
        next_feel = clock.now();  // a cab that comes back gets the pedal feel at once
      } else if (ev == serial::LinkEvent::kReconnectFailed) {
        const std::uint64_t n = link.stats().reconnect_failures;
        if (!quiet && (n <= 3 || n % 10 == 0))
          std::cerr << "drivesim-cab: reconnect failed (" << n << "): " << link.last_error()
                    << "\n";
      }
      clock.sleep_until(std::min(std::min(next_torque, next_instr), now + 1'000'000));
    }

    now = clock.now();
    if (now >= next_core_check) {
      next_core_check = now + 100'000'000;
      if (core_alive && !nonrt::core_running(*seg)) {
        core_alive = false;
        const bool clean =
            cs.status.run_state.load() == static_cast<std::uint32_t>(shm::CoreRunState::kStopped);
        core_died = !clean;
        std::cerr << "drivesim-cab: the core " << (clean ? "stopped" : "died")
                  << "; ramping the torque to zero and exiting\n";
        stopping = true;
      }
    }
    // The torque follows the cab's input stream (right after each CabInputs, at most at twice
    // torque_rate_hz), and the timer keeps it going at torque_rate_hz when inputs stop.
    const bool input_due = new_input && now - last_torque_sent >= torque_period / 2;
    if (input_due || now >= next_torque) {
      new_input = false;
      last_torque_sent = now;
      const bool ok = cs.vehicle_state.load(vs) == shm::ReadStatus::kOk;
      const bool was_fresh = watch.fresh();
      const bool fresh = watch.update(ok, vs.tick, now);
      if (was_fresh && !fresh && core_alive && !quiet)
        std::cerr << "drivesim-cab: the core's state is stale (no new tick for "
                  << host.torque.stale_state_ms << " ms): torque ramping to zero\n";
      if (!was_fresh && fresh && stale_said && !quiet)
        std::cerr << "drivesim-cab: the core's state is fresh again\n";
      stale_said |= was_fresh && !fresh;
      // Not live while the link is down either: after a reconnect the torque starts from zero.
      const bool live = fresh && core_alive && !stopping && !no_torque && link.connected();
      limiter.step(vs.steering_torque_nm, live, static_cast<double>(now - last_limiter) * 1e-9);
      last_limiter = now;
      if (link.connected()) link.send(cab::torque_command(limiter, echo_seq), kWriteTimeout);
      next_torque = now + torque_period;
    }
    if (now >= next_instr) {
      protocol::Instruments ins{};
      if (link.connected() &&
          cab::instruments_from_state(vs, watch.fresh() && core_alive, selector, buttons, ins))
        link.send(ins, kWriteTimeout);
      next_instr += instr_period;
      if (next_instr < now) next_instr = now + instr_period;
    }
    if (host.pedal_feel && now >= next_feel) {
      if (link.connected()) link.send(*host.pedal_feel, kWriteTimeout);
      next_feel = now + 1'000'000'000;  // 1 Hz (docs/protocols/cab.md)
    }
    if (link.connected() && now - last_status > status_timeout && !status_missing_said) {
      std::cerr << "drivesim-cab: no CabStatus from the cab for " << host.status_timeout_ms
                << " ms: cab reported faulty\n";
      status_missing_said = true;
    }
    const std::uint64_t errs = rx_errors(link.rx_counters());
    if (now >= next_report) {
      next_report += 1'000'000'000;
      if (errs != reported_rx_errors && !quiet) {
        std::cerr << "drivesim-cab: " << errs - reported_rx_errors
                  << " bad frame(s) refused (last: " << protocol::to_string(link.last_rx_error())
                  << ")\n";
        reported_rx_errors = errs;
      }
      if (clamped_inputs > 0 && !quiet) {
        std::cerr << "drivesim-cab: " << clamped_inputs
                  << " input(s) with a sensor outside its calibration table (held at the end):";
        if (clamped_bits & protocol::kClampedSteering) std::cerr << " steering";
        if (clamped_bits & protocol::kClampedAccelerator) std::cerr << " accelerator";
        if (clamped_bits & protocol::kClampedBrake) std::cerr << " brake";
        if (clamped_bits & protocol::kClampedClutch) std::cerr << " clutch";
        std::cerr << "\n";
        clamped_inputs = 0;
        clamped_bits = 0;
      }
      if (verbose)
        std::cerr << "drivesim-cab: t=" << (now - start) / 1'000'000'000 << " s, link "
                  << (link.connected() ? "up" : "down") << ", inputs " << seq << ", torque "
                  << limiter.command_nm() << " N·m" << (limiter.enabled() ? "" : " (motor off)")
                  << ", core tick " << cs.status.ticks.load() << "\n";
    }
  }

  // Leave the motor off: one last command with enable = 0 (the limiter is at zero or the cab's
  // own 50 ms watchdog ramps it down).
  if (link.connected()) {
    protocol::TorqueCommand off{};
    off.echo_seq = echo_seq;
    link.send(off, kWriteTimeout);
  }
  cs.driver_input.release_producer(pid);
  if (!quiet) {
    const auto& st = link.stats();
    const auto& rx = link.rx_counters();
    std::cerr << "drivesim-cab: done: " << seq << " inputs pushed, " << st.tx_frames
              << " frames sent, " << st.connects << " connect(s), " << st.disconnects
              << " hang-up(s), " << rx_errors(rx) << " bad frame(s), " << rx.frames_lost
              << " frame(s) lost in sequence gaps\n";
  }
  return core_died ? 1 : 0;
}
