// drivesim-audio: the audio system. Renders a recorded run (telemetry CSV), or a running core's
// vehicle state live, into a WAV file and/or through ALSA with the synthesis model of
// docs/audio.md. (Non-real-time process; a reader of the core's segment only.)

#include <getopt.h>
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <memory>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "drivesim/audio/config.hpp"
#include "drivesim/audio/live.hpp"
#include "drivesim/audio/offline.hpp"
#include "drivesim/audio/sink.hpp"
#include "drivesim/audio/telemetry.hpp"
#include "drivesim/config/rig.hpp"
#include "drivesim/driver/scenario.hpp"
#include "drivesim/nonrt/cli_number.hpp"
#include "drivesim/nonrt/core_attach.hpp"
#include "drivesim/version.hpp"

namespace {

namespace fs = std::filesystem;
using namespace drivesim;

constexpr const char* kUsage =
    R"(usage: drivesim-audio --telemetry FILE.csv (--out FILE.wav | --alsa DEVICE) [options]
       drivesim-audio --live [--source shm|dds] [--instance NAME] (--out FILE.wav | --alsa DEVICE)
                      [--duration S]
                      [options]

The audio system: synthesises engine (firing-order harmonics shaped by load, cycle-to-cycle
variation), tyre rolling noise, tyre squeal from slip, wind, brake and gear-whine noise and the
environment's ambience from the vehicle's state, at 48 kHz mono (docs/audio.md).

Offline mode (--telemetry): reads a run's telemetry CSV, interpolates between its rows, renders
it block by block as fast as it can (or at the device's pace with --alsa) and writes a WAV file
and/or plays it through ALSA. `drivesim offline --out DIR` writes such a CSV (DIR/telemetry.csv),
as does `drivesim record --csv FILE`; the other columns in it are ignored. Columns by name:
  required  t_s [s, increasing], speed_mps [m/s], engine_rpm [rpm], throttle [0..1],
            brake [0..1], gear [-1 reverse, 0 neutral, 1..]
  optional  slip_ratio_max [-], slip_angle_max_rad [rad] (max |kappa|, |alpha| over the
            four tyres; without both there is no squeal), engine_load [0..1] (used instead
            of throttle), environment_level [0..1]
A run whose first row lies within one row interval after 0 is rendered from t = 0.

Live mode (--live): attaches to the running drivesim-core's shared memory (instance NAME), or
with --source dds subscribes to the drivesim_VehicleState topic drivesim-bridge publishes,
reads its latest vehicle state once per block (a seqlock read: the core is never blocked or
slowed) and renders that block. The audio clock sets the pace: the blocking ALSA writes, or
for a WAV file alone one CLOCK_MONOTONIC absolute sleep per block (the file's length follows
the wall clock). It starts with the core's first published state and ends when the core stops,
after --duration, or on SIGINT/SIGTERM (the WAV file is then closed properly). Engine sound needs
a vehicle model with an engine in the core (acura_tsx_lumped16.toml, as the shipped rig file
selects); the single-track model publishes no engine speed, so there is no engine sound.

options:
  -t, --telemetry FILE     offline: the run to render (CSV as above)
      --live               live: render the running core's vehicle state
      --source shm|dds     live: the core's seqlock in shared memory (default), or the DDS
                           topic from drivesim-bridge (another machine, or a second network
                           namespace); over DDS the core counts as stopped when its RigStatus
                           says so or no state arrived for 1 s
      --instance NAME      live, shm: the core's instance (default: default)
      --dds-config FILE    live, dds: Cyclone DDS configuration (default: config/dds/loopback.xml,
                           shared memory through iox-roudi; loopback-noshm.xml: UDP only)
      --dds-domain N       live, dds: DDS domain id 0 … 230 (default: 0)
      --wait S             live: wait up to S seconds for the core to appear and publish its
                           first state (default: 10)
  -d, --duration S         live: stop after S seconds of audio (default: when the core stops)
  -o, --out FILE           write a WAV file (48000 Hz, mono)
      --wav-format F       pcm16 (default) or float (32-bit float samples)
      --alsa DEVICE        play through the ALSA PCM DEVICE ("default", "hw:0,0", "null")
      --channels N         ALSA channels, each gets the mono mix (default: 2)
      --period-ms MS       ALSA period to request (default: 5); the device may round it
      --periods N          ALSA periods per buffer (default: 3); latency ~ period x periods,
                           warned about when the granted buffer is 20 ms or more
  -c, --config FILE        synthesis parameters (default: config/audio/sedan.toml in the
                           working directory, else beside the build, else the
                           installed PREFIX/share/drivesim/config/audio/sedan.toml)
      --seed N             noise seed (default: audio.seed of the config); the same seed and
                           run give the same samples, bit for bit (offline)
      --block-ms MS        render block, inputs are sampled once per block (default: 5,
                           range 0.1 .. 100); live, the latency from the state to the sound is
                           one block plus the ALSA buffer
      --environment LEVEL  ambience level 0..1 (default: the scenario's, else offline the
                           run's environment_level column, else environment.default_level of
                           the config)
      --scenario FILE      the scenario that ran: its [environment] ambience_level sets the
                           environment sound (config/scenarios/*.toml)
  -q, --quiet              no progress, only the summary and errors
  -h, --help               this text
      --version            print the version

exit status: 0 ok, 1 runtime failure (a sink failed, no running core), 2 bad usage,
configuration or CSV
)";

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

[[noreturn]] void usage_error(const std::string& m) {
  std::cerr << "drivesim-audio: " << m << "\n(see drivesim-audio --help)\n";
  std::exit(2);
}

double number(const char* opt, const char* s, double lo, double hi) {
  if (const auto v = nonrt::parse_number(s, lo, hi)) return *v;
  usage_error(std::string(opt) + ": '" + s + "' is not a number in " + nonrt::range_text(lo, hi));
}

std::string db(double v) {
  char b[32];
  if (v <= -199.0) return "-inf dBFS";
  std::snprintf(b, sizeof b, "%.1f dBFS", v);
  return b;
}

void print_summary(const audio::OfflineSummary& sum, std::uint64_t seed, bool squeal) {
  std::printf("duration      %.3f s (%llu samples at 48000 Hz, seed %llu)\n", sum.duration_s,
              static_cast<unsigned long long>(sum.frames), static_cast<unsigned long long>(seed));
  std::printf("peak          %s (%.4f)\n", db(sum.peak_dbfs).c_str(), sum.peak);
  std::printf("rms           %s\n", db(sum.rms_dbfs).c_str());
  for (std::size_t i = 0; i < audio::kComponents; ++i) {
    const auto comp = static_cast<audio::Component>(i);
    std::printf("  %-12s %s%s\n", audio::component_name(comp),
                db(sum.component_rms_dbfs[i]).c_str(),
                comp == audio::Component::kSqueal && !squeal ? " (no slip columns)" : "");
  }
  std::printf("limited       %llu samples\n", static_cast<unsigned long long>(sum.limited_samples));
  if (sum.nonfinite) {
    std::printf("non-finite    %llu values replaced by 0\n",
                static_cast<unsigned long long>(sum.nonfinite));
  }
}

}  // namespace

int main(int argc, char** argv) {
  enum {
    kWavFormat = 256,
    kAlsa,
    kChannels,
    kPeriodMs,
    kPeriods,
    kSeed,
    kBlockMs,
    kEnvironment,
    kScenario,
    kLive,
    kInstance,
    kWait,
    kSource,
    kDdsConfig,
    kDdsDomain,
    kVersionOpt
  };
  static const option longopts[] = {{"telemetry", required_argument, nullptr, 't'},
                                    {"live", no_argument, nullptr, kLive},
                                    {"instance", required_argument, nullptr, kInstance},
                                    {"wait", required_argument, nullptr, kWait},
                                    {"source", required_argument, nullptr, kSource},
                                    {"dds-config", required_argument, nullptr, kDdsConfig},
                                    {"dds-domain", required_argument, nullptr, kDdsDomain},
                                    {"duration", required_argument, nullptr, 'd'},
                                    {"out", required_argument, nullptr, 'o'},
                                    {"wav-format", required_argument, nullptr, kWavFormat},
                                    {"alsa", required_argument, nullptr, kAlsa},
                                    {"channels", required_argument, nullptr, kChannels},
                                    {"period-ms", required_argument, nullptr, kPeriodMs},
                                    {"periods", required_argument, nullptr, kPeriods},
                                    {"config", required_argument, nullptr, 'c'},
                                    {"seed", required_argument, nullptr, kSeed},
                                    {"block-ms", required_argument, nullptr, kBlockMs},
                                    {"environment", required_argument, nullptr, kEnvironment},
                                    {"scenario", required_argument, nullptr, kScenario},
                                    {"quiet", no_argument, nullptr, 'q'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, kVersionOpt},
                                    {nullptr, 0, nullptr, 0}};
  std::optional<fs::path> telemetry, out, config_file;
  std::optional<std::string> alsa_device, instance;
  std::optional<double> wait_s, duration_s;
  bool live = false;
  dds::StateSourceChoice source;
  bool source_given = false;
  audio::WavOptions wav;
  audio::AlsaOptions alsa;
  std::optional<std::uint64_t> seed;
  std::optional<double> environment;
  std::string scenario_file;
  double block_ms = 5.0;
  bool quiet = false;
  opterr = 0;
  int c;
  while ((c = getopt_long(argc, argv, ":t:d:o:c:qh", longopts, nullptr)) != -1) {
    switch (c) {
      case 't':
        telemetry = optarg;
        break;
      case kLive:
        live = true;
        break;
      case kInstance:
        instance = optarg;
        if (!config::valid_instance_name(*instance))
          usage_error(std::string("--instance: invalid name '") + optarg + "'");
        break;
      case kWait:
        wait_s = number("--wait", optarg, 0, 3600);
        break;
      case kSource: {
        const auto k = dds::parse_state_source_kind(optarg);
        if (!k) usage_error(std::string("--source: '") + optarg + "' is not shm or dds");
        source.kind = *k;
        source_given = true;
        break;
      }
      case kDdsConfig:
        source.dds_config = optarg;
        source_given = true;
        break;
      case kDdsDomain: {
        const auto d = dds::parse_dds_domain(optarg);
        if (!d)
          usage_error(std::string("--dds-domain: '") + optarg + "' is not a domain id 0 … 230");
        source.dds_domain = *d;
        source_given = true;
        break;
      }
      case 'd':
        duration_s = number("--duration", optarg, 0.001, 1e6);
        break;
      case 'o':
        out = optarg;
        break;
      case 'c':
        config_file = optarg;
        break;
      case kWavFormat:
        if (std::strcmp(optarg, "pcm16") == 0) {
          wav.format = audio::WavFormat::kPcm16;
        } else if (std::strcmp(optarg, "float") == 0) {
          wav.format = audio::WavFormat::kFloat32;
        } else {
          usage_error(std::string("--wav-format: '") + optarg + "' is not pcm16 or float");
        }
        break;
      case kAlsa:
        alsa_device = optarg;
        break;
      case kChannels:
        alsa.channels = static_cast<unsigned>(number("--channels", optarg, 1, 8));
        if (alsa.channels != number("--channels", optarg, 1, 8))
          usage_error("--channels: not a whole number");
        break;
      case kPeriodMs:
        alsa.period_ms = number("--period-ms", optarg, 0.5, 100);
        break;
      case kPeriods: {
        const double p = number("--periods", optarg, 2, 16);
        if (p != std::floor(p)) usage_error("--periods: not a whole number");
        alsa.periods = static_cast<unsigned>(p);
        break;
      }
      case kSeed: {
        char* end = nullptr;
        errno = 0;
        const unsigned long long v = std::strtoull(optarg, &end, 10);
        if (end == optarg || *end || errno || optarg[0] == '-')
          usage_error(std::string("--seed: '") + optarg + "' is not a non-negative integer");
        seed = v;
        break;
      }
      case kBlockMs:
        block_ms = number("--block-ms", optarg, 0.1, 100);
        break;
      case kEnvironment:
        environment = number("--environment", optarg, 0, 1);
        break;
      case kScenario:
        scenario_file = optarg;
        break;
      case 'q':
        quiet = true;
        break;
      case 'h':
        std::cout << kUsage;
        return 0;
      case kVersionOpt:
        std::cout << "drivesim-audio " << drivesim::kVersion << "\n";
        return 0;
      case ':':
        usage_error(std::string(argv[optind - 1]) + " needs a value");
      default:
        usage_error(std::string("unknown option '") + argv[optind - 1] + "'");
    }
  }
  if (optind < argc) usage_error(std::string("unexpected argument '") + argv[optind] + "'");
  if (live == telemetry.has_value()) {
    usage_error(live ? "--live and --telemetry exclude each other"
                     : "give --telemetry FILE.csv (a recorded run) or --live (a running core)");
  }
  if (!live && (instance || wait_s || duration_s || source_given)) {
    usage_error(std::string(instance     ? "--instance"
                            : wait_s     ? "--wait"
                            : duration_s ? "--duration"
                                         : "--source/--dds-config/--dds-domain") +
                " is for --live");
  }
  if (!out && !alsa_device) usage_error("nothing to do: give --out FILE.wav and/or --alsa DEVICE");

  // ---- configure (may allocate, may fail with exit 2) ------------------------------------
  const fs::path cfg_path =
      config_file ? *config_file : config::find_shipped_file("config/audio/sedan.toml");
  audio::AudioModel model;
  audio::Telemetry run;
  try {
    model = audio::load_audio_model(cfg_path);
    if (telemetry) run = audio::read_telemetry_csv(*telemetry);
    // The scenario's environment sound, unless --environment says otherwise.
    if (!scenario_file.empty()) {
      const driver::Scenario sc = driver::load_scenario(scenario_file);
      if (!environment && sc.environment.ambience_level)
        environment = *sc.environment.ambience_level;
    }
  } catch (const std::exception& e) {
    std::cerr << "drivesim-audio: " << e.what() << "\n";
    return 2;
  }

  // Live: the core first, so that without one no empty WAV file is left behind.
  const std::string inst = instance.value_or("default");
  const double wait = wait_s.value_or(10.0);
  std::unique_ptr<dds::VehicleStateSource> src;
  if (live) {
    source.instance = inst;
    source.wait_s = wait;
    try {
      src = dds::make_state_source(source, !quiet);
    } catch (const std::exception& e) {
      std::cerr << "drivesim-audio: " << e.what() << "\n";
      return 1;
    }
    if (!src->alive()) {
      std::cerr << "drivesim-audio: the core of instance '" << inst << "' (" << src->describe()
                << ") is not running\n";
      return 1;
    }
  }

  std::vector<std::unique_ptr<audio::AudioSink>> owned;
  std::unique_ptr<audio::AlsaSink> alsa_sink;
  std::vector<audio::AudioSink*> sinks;
  try {
    // The device first: when it cannot be opened no empty WAV file is left behind.
    if (alsa_device) {
      alsa.device = *alsa_device;
      alsa.max_block_frames =
          static_cast<std::size_t>(std::lround(block_ms * audio::kSampleRateHz / 1000.0));
      alsa_sink = audio::open_alsa_sink(alsa);
    }
    if (out) {
      owned.push_back(audio::open_wav_sink(*out, wav));
      sinks.push_back(owned.back().get());
    }
    if (alsa_sink) sinks.push_back(alsa_sink.get());
  } catch (const std::exception& e) {
    std::cerr << "drivesim-audio: " << e.what() << "\n";
    return 1;
  }

  const bool squeal = live || run.has_slip_ratio || run.has_slip_angle;
  if (!quiet) {
    std::cerr << "drivesim-audio: config " << cfg_path.string() << "\n";
    if (live) {
      std::cerr << "drivesim-audio: live from " << src->describe();
      if (auto* shm_src = dynamic_cast<dds::ShmStateSource*>(src.get()))
        std::cerr << ", instance '" << inst << "', core pid "
                  << shm_src->segment().as<shm::CoreSegment>().header.writer_pid;
      std::cerr << ", paced by " << (alsa_sink ? "the ALSA device" : "CLOCK_MONOTONIC")
                << ", block " << block_ms << " ms\n";
    } else {
      std::cerr << "drivesim-audio: run " << run.file.string() << ": " << run.rows.size()
                << " rows, " << run.duration_s() << " s\n";
      if (!squeal) {
        std::cerr << "drivesim-audio: the run has no slip_ratio_max or slip_angle_max_rad column:"
                     " rendering without tyre squeal\n";
      } else if (!run.has_slip_ratio || !run.has_slip_angle) {
        std::cerr << "drivesim-audio: squeal from "
                  << (run.has_slip_ratio ? "slip_ratio_max" : "slip_angle_max_rad")
                  << " only (the other column is absent)\n";
      }
      if (!run.has_engine_load) std::cerr << "drivesim-audio: engine load from throttle\n";
      if (std::all_of(run.rows.begin(), run.rows.end(),
                      [](const audio::TelemetryRow& r) { return r.engine_rpm <= 0.0; })) {
        std::cerr << "drivesim-audio: engine_rpm is 0 throughout (a vehicle model without an "
                     "engine): no engine sound\n";
      }
    }
    for (auto* s : sinks) std::cerr << "drivesim-audio: output " << s->describe() << "\n";
    if (alsa_sink && alsa_sink->config().latency_ms() >= 20.0) {
      std::cerr << "drivesim-audio: warning: ALSA buffer is " << alsa_sink->config().latency_ms()
                << " ms (>= 20 ms); ask for a smaller --period-ms or fewer --periods\n";
    }
  }
  const std::uint64_t the_seed = seed ? *seed : model.seed;

  if (live) {
    struct sigaction sa {};
    sa.sa_handler = on_signal;
    sa.sa_flags = SA_RESETHAND;  // a second signal ends the program even if a sink hangs
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    audio::LiveOptions lo;
    lo.seed = the_seed;
    lo.block_ms = block_ms;
    lo.environment_level = environment.value_or(model.environment.default_level);
    lo.duration_s = duration_s.value_or(0.0);
    lo.pace_by_clock = !alsa_sink;
    if (alsa_sink) lo.device_buffer_s = alsa_sink->config().latency_ms() * 1e-3;
    lo.first_state_wait_s = wait;
    lo.stop = &g_stop;
    if (!quiet) {
      lo.progress = [](double t, const shm::VehicleState& v) {
        std::fprintf(stderr,
                     "drivesim-audio: live %6.1f s: core t %.1f s, %.1f m/s, %.0f rpm, gear %d\n",
                     t, static_cast<double>(v.sim_time_ns) * 1e-9, std::hypot(v.vx_mps, v.vy_mps),
                     v.engine_speed_radps * 30.0 / std::numbers::pi, static_cast<int>(v.gear));
      };
    }
    audio::LiveSummary ls;
    try {
      ls = audio::render_live(model, *src, sinks, lo);
      for (auto* s : sinks) s->close();
    } catch (const std::exception& e) {
      std::cerr << "drivesim-audio: " << e.what() << "\n";
      return 1;
    }
    print_summary(ls.audio, the_seed, true);
    std::printf("live          %s '%s', ended: %s, %.3f s wall clock\n",
                source.kind == dds::StateSourceKind::kDds ? "dds domain" : "instance",
                source.kind == dds::StateSourceKind::kDds
                    ? std::to_string(source.dds_domain).c_str()
                    : inst.c_str(),
                audio::live_end_name(ls.end), ls.wall_s);
    std::printf(
        "core ticks    %llu .. %llu; %llu blocks, %llu with a new state, %llu busy reads,"
        " %llu before the first state\n",
        static_cast<unsigned long long>(ls.first_tick),
        static_cast<unsigned long long>(ls.last_tick), static_cast<unsigned long long>(ls.blocks),
        static_cast<unsigned long long>(ls.fresh_blocks),
        static_cast<unsigned long long>(ls.busy_reads),
        static_cast<unsigned long long>(ls.unpublished_blocks));
    if (!alsa_sink) {
      std::printf("pacing        CLOCK_MONOTONIC, %llu late blocks (worst %.1f ms)\n",
                  static_cast<unsigned long long>(ls.late_blocks), ls.max_lateness_ms);
    } else {
      std::printf(
          "pacing        the ALSA device; %llu blocks held back by the clock (a device"
          " that does not block, such as 'null')\n",
          static_cast<unsigned long long>(ls.capped_blocks));
    }
    if (ls.max_engine_speed_radps <= 0.0) {
      std::printf(
          "note          the core published no engine speed (its vehicle model has no "
          "engine): no engine sound\n");
    }
  } else {
    audio::OfflineOptions opt;
    opt.seed = the_seed;
    opt.block_ms = block_ms;
    opt.environment_level = environment;
    opt.default_environment_level = model.environment.default_level;
    const double dur = run.duration_s();
    if (!quiet) {
      opt.progress = [dur](double f) {
        std::fprintf(stderr, "drivesim-audio: rendering %3.0f%% (%.1f / %.1f s)\n", 100.0 * f,
                     f * dur, dur);
      };
    }
    audio::OfflineSummary sum;
    try {
      sum = audio::render_run(model, run, sinks, opt);
      for (auto* s : sinks) s->close();
    } catch (const std::exception& e) {
      std::cerr << "drivesim-audio: " << e.what() << "\n";
      return 1;
    }
    print_summary(sum, the_seed, squeal);
  }
  if (out) std::printf("file          %s\n", out->c_str());
  if (alsa_sink) {
    std::printf("alsa          %s, %llu underruns\n", alsa_sink->describe().c_str(),
                static_cast<unsigned long long>(alsa_sink->underruns()));
  }
  return 0;
}
