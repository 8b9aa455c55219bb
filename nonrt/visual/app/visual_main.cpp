// drivesim-visual: renders the driving scene of a scenario from the driver's eye point, offline
// from a recorded run (PNG frames and, with ffmpeg, an MP4) or live from a running core's
// vehicle state (its seqlock, or the DDS topic drivesim-bridge publishes) with transport-delay
// compensation (docs/visual.md).

#include <getopt.h>
#include <signal.h>
#include <time.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include "drivesim/config/reader.hpp"
#include "drivesim/driver/scenario.hpp"
#include "drivesim/nonrt/core_attach.hpp"
#include "drivesim/shm/core_segment.hpp"
#include "drivesim/version.hpp"
#include "drivesim/visual/database.hpp"
#include "drivesim/visual/histogram.hpp"
#include "drivesim/visual/live.hpp"
#include "drivesim/visual/renderer.hpp"
#include "drivesim/visual/scene.hpp"
#include "drivesim/visual/telemetry.hpp"

namespace fs = std::filesystem;
using namespace drivesim;

namespace {

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

void usage(std::FILE* f) {
  std::fputs(
      R"(drivesim-visual: the driving scene of a scenario from the driver's eye point (EGL, OpenGL ES 3)

Offline (a recorded run to PNG frames, and an MP4 when ffmpeg is installed):
  drivesim-visual --scenario FILE --telemetry DIR/telemetry.csv --out DIR [options]
Live (a running drivesim-core's vehicle state, at the display rate):
  drivesim-visual --scenario FILE --live [--instance NAME] [--duration S] [--out DIR] [options]

  --scenario FILE       the scenario (road, objects, [environment]: fog and time of day)
  --telemetry CSV       offline: drivesim offline's DIR/telemetry.csv or drivesim record's CSV;
                        columns read by name (t_s, x_m, y_m, z_m, roll_rad, pitch_rad, yaw_rad)
  --out DIR             offline: where frame_00000.png … and run.mp4 go (created);
                        live: save the frames there too (optional)
  --fps N               frame rate: offline frames per simulated second, live the display
                        rate (default 30)
  --size WxH            one channel's resolution in pixels (default: the database's, 640x480)
  --fov HxV             one channel's field of view in degrees (default 42x32, the seed paper's)
  --channels N          channels side by side, each HxV, turned by H degrees from each other
  --eye X,Y,Z           the driver's eye from the CG, vehicle frame (x fwd, y left, z up) [m]
  --msaa N              multisample anti-aliasing with N samples (0: off, the default)
  --fog M               distance fog with a meteorological visibility of M metres
  --no-fog              no fog, whatever the scenario says
  --night               night (dark sky, headlight cones); --day: day
  --from S              offline: first frame at S seconds of the run (default: its start)
  --duration S          offline: render S seconds; live: stop after S seconds
  --no-video            offline: PNG frames only, even when ffmpeg is installed
  --no-hood             leave the car's hood out
  --database FILE       the visual database manifest (default config/visual/visual.toml)
  --display MODE        where the frames go: headless (the default: an off-screen framebuffer,
                        no display needed) or x11 (also presented in a window of the frame's
                        size on the X server named by $DISPLAY, EGL_PLATFORM_X11, swap
                        interval 1; with --out the frames saved are the window's contents)
  --live                live mode (the core's state from --source)
  --source shm|dds      live: shm (default) reads the vehicle-state seqlock of the core named by
                        --instance on this machine; dds subscribes to the drivesim_VehicleState
                        topic drivesim-bridge publishes (any machine on the DDS network)
  --instance NAME       the core's instance (default "default"; --source shm)
  --wait S              live: wait up to S seconds for the core's segment and its first state
                        (default 5)
  --dds-config FILE     --source dds: Cyclone DDS configuration (default config/dds/loopback.xml,
                        shared memory through iox-roudi; loopback-noshm.xml: UDP only; a network
                        one made from network.example.xml for another machine)
  --dds-domain N        --source dds: DDS domain id 0 … 230 (default 0, as the bridge's)
  --no-predict          live: draw the latest state as it is (no transport-delay compensation)
  --display-latency-ms MS  live: scan-out latency added to the measured delay (default one frame)
  --histogram FILE      write the per-frame timing histograms (render time, state age) there
  -q, --quiet           no progress lines
  --version             print the version
  -h, --help            this help

Exit status: 0 ok, 1 runtime failure (no EGL, no X server at $DISPLAY, unreadable telemetry),
2 bad usage or configuration.
)",
      f);
}

bool parse_pair(const char* s, double& a, double& b) {
  return std::sscanf(s, "%lfx%lf", &a, &b) == 2;
}

double now_s() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

bool have_ffmpeg() { return std::system("command -v ffmpeg >/dev/null 2>&1") == 0; }

}  // namespace

int main(int argc, char** argv) {
  std::optional<fs::path> scenario_file, telemetry_file, out_dir, database_file, histogram_file;
  double fps = 30, from_s = -1, duration_s = 0, wait_s = 5, display_latency_ms = -1;
  std::optional<double> fog;
  bool no_fog = false, quiet = false, no_video = false, no_hood = false, live = false,
       predict_on = true;
  std::optional<bool> night;
  std::optional<std::pair<int, int>> size;
  std::optional<std::pair<double, double>> fov;
  std::optional<int> channels, msaa;
  std::optional<Eigen::Vector3d> eye;
  std::string instance = "default";
  dds::StateSourceChoice source;
  visual::OutputOptions output;

  enum {
    kScenario = 256,
    kTelemetry,
    kOut,
    kFps,
    kSize,
    kFov,
    kChannels,
    kEye,
    kFog,
    kNoFog,
    kNight,
    kDay,
    kFrom,
    kDuration,
    kNoVideo,
    kNoHood,
    kDatabase,
    kLive,
    kInstance,
    kWait,
    kNoPredict,
    kDisplayLatency,
    kHistogram,
    kMsaa,
    kDisplay,
    kSource,
    kDdsConfig,
    kDdsDomain,
    kVersionOpt
  };
  const option opts[] = {{"scenario", required_argument, nullptr, kScenario},
                         {"telemetry", required_argument, nullptr, kTelemetry},
                         {"out", required_argument, nullptr, kOut},
                         {"fps", required_argument, nullptr, kFps},
                         {"size", required_argument, nullptr, kSize},
                         {"fov", required_argument, nullptr, kFov},
                         {"channels", required_argument, nullptr, kChannels},
                         {"eye", required_argument, nullptr, kEye},
                         {"fog", required_argument, nullptr, kFog},
                         {"no-fog", no_argument, nullptr, kNoFog},
                         {"night", no_argument, nullptr, kNight},
                         {"day", no_argument, nullptr, kDay},
                         {"from", required_argument, nullptr, kFrom},
                         {"duration", required_argument, nullptr, kDuration},
                         {"no-video", no_argument, nullptr, kNoVideo},
                         {"no-hood", no_argument, nullptr, kNoHood},
                         {"database", required_argument, nullptr, kDatabase},
                         {"live", no_argument, nullptr, kLive},
                         {"instance", required_argument, nullptr, kInstance},
                         {"wait", required_argument, nullptr, kWait},
                         {"no-predict", no_argument, nullptr, kNoPredict},
                         {"display-latency-ms", required_argument, nullptr, kDisplayLatency},
                         {"histogram", required_argument, nullptr, kHistogram},
                         {"msaa", required_argument, nullptr, kMsaa},
                         {"display", required_argument, nullptr, kDisplay},
                         {"source", required_argument, nullptr, kSource},
                         {"dds-config", required_argument, nullptr, kDdsConfig},
                         {"dds-domain", required_argument, nullptr, kDdsDomain},
                         {"quiet", no_argument, nullptr, 'q'},
                         {"version", no_argument, nullptr, kVersionOpt},
                         {"help", no_argument, nullptr, 'h'},
                         {nullptr, 0, nullptr, 0}};
  auto bad = [](const std::string& what) {
    std::fprintf(stderr, "drivesim-visual: %s (see --help)\n", what.c_str());
    return 2;
  };
  int c;
  while ((c = getopt_long(argc, argv, "qh", opts, nullptr)) != -1) {
    switch (c) {
      case kScenario:
        scenario_file = optarg;
        break;
      case kTelemetry:
        telemetry_file = optarg;
        break;
      case kOut:
        out_dir = optarg;
        break;
      case kFps:
        fps = std::atof(optarg);
        if (!(fps >= 1 && fps <= 1000)) return bad("--fps must be 1 … 1000");
        break;
      case kSize: {
        double w = 0, h = 0;
        if (!parse_pair(optarg, w, h) || w < 8 || h < 8 || w > 8192 || h > 8192) {
          return bad("--size wants WxH, 8 … 8192 each");
        }
        size = std::pair{static_cast<int>(w), static_cast<int>(h)};
        break;
      }
      case kFov: {
        double h = 0, v = 0;
        if (!parse_pair(optarg, h, v) || h < 1 || v < 1 || h > 170 || v > 170) {
          return bad("--fov wants HxV in degrees, 1 … 170 each");
        }
        fov = std::pair{h, v};
        break;
      }
      case kChannels:
        channels = std::atoi(optarg);
        if (*channels < 1 || *channels > 8) return bad("--channels must be 1 … 8");
        break;
      case kEye: {
        double x, y, z;
        if (std::sscanf(optarg, "%lf,%lf,%lf", &x, &y, &z) != 3) return bad("--eye wants X,Y,Z");
        eye = Eigen::Vector3d(x, y, z);
        break;
      }
      case kFog:
        fog = std::atof(optarg);
        if (!(*fog >= 1 && *fog <= 100000)) return bad("--fog must be 1 … 100000 m");
        break;
      case kNoFog:
        no_fog = true;
        break;
      case kNight:
        night = true;
        break;
      case kDay:
        night = false;
        break;
      case kFrom:
        from_s = std::atof(optarg);
        break;
      case kDuration:
        duration_s = std::atof(optarg);
        if (!(duration_s > 0)) return bad("--duration must be positive");
        break;
      case kNoVideo:
        no_video = true;
        break;
      case kNoHood:
        no_hood = true;
        break;
      case kDatabase:
        database_file = optarg;
        break;
      case kLive:
        live = true;
        break;
      case kInstance:
        instance = optarg;
        break;
      case kWait:
        wait_s = std::atof(optarg);
        break;
      case kNoPredict:
        predict_on = false;
        break;
      case kDisplayLatency:
        display_latency_ms = std::atof(optarg);
        break;
      case kHistogram:
        histogram_file = optarg;
        break;
      case kMsaa:
        msaa = std::atoi(optarg);
        if (*msaa < 0 || *msaa > 16) return bad("--msaa must be 0 … 16");
        break;
      case kDisplay:
        if (std::string(optarg) == "headless") {
          output.output = visual::Output::kHeadless;
        } else if (std::string(optarg) == "x11") {
          output.output = visual::Output::kX11;
        } else {
          return bad(std::string("--display wants headless or x11, not '") + optarg + "'");
        }
        break;
      case kSource: {
        const auto k = dds::parse_state_source_kind(optarg);
        if (!k) return bad(std::string("--source wants shm or dds, not '") + optarg + "'");
        source.kind = *k;
        break;
      }
      case kDdsConfig:
        source.dds_config = optarg;
        break;
      case kDdsDomain: {
        const auto d = dds::parse_dds_domain(optarg);
        if (!d)
          return bad(std::string("--dds-domain wants a domain id 0 … 230, not '") + optarg + "'");
        source.dds_domain = *d;
        break;
      }
      case 'q':
        quiet = true;
        break;
      case kVersionOpt:
        std::printf("drivesim-visual %s\n", kVersion);
        return 0;
      case 'h':
        usage(stdout);
        return 0;
      default:
        usage(stderr);
        return 2;
    }
  }
  if (optind < argc) return bad(std::string("unexpected argument '") + argv[optind] + "'");
  if (!scenario_file) return bad("--scenario is required");
  if (!live && (!telemetry_file || !out_dir))
    return bad("offline mode needs --telemetry and --out");
  if (live && telemetry_file) return bad("--live and --telemetry exclude each other");
  if (!live && source.kind == dds::StateSourceKind::kDds) return bad("--source dds needs --live");

  driver::Scenario scen;
  visual::VisualDatabase db;
  try {
    scen = driver::load_scenario(*scenario_file);
    db = visual::load_database(database_file ? *database_file : visual::default_database_path());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "drivesim-visual: %s\n", e.what());
    return 2;
  }
  visual::CameraConfig cam = db.camera;
  if (size) {
    cam.width_px = size->first;
    cam.height_px = size->second;
  }
  if (fov) {
    cam.fov_h_deg = fov->first;
    cam.fov_v_deg = fov->second;
  }
  if (channels) {
    cam.channels = *channels;
    cam.channel_yaw_deg.clear();
  }
  if (eye) cam.eye_m = *eye;
  if (msaa) cam.msaa_samples = *msaa;
  visual::Environment env = visual::environment_of(scen);
  if (fog) env.fog_visibility_m = *fog;
  if (no_fog) env.fog_visibility_m = 0;
  if (night) env.night = *night;

  const double t_setup = now_s();
  visual::SceneOptions so;
  so.hood = !no_hood;
  const visual::SceneModel scene = visual::build_scene(scen, db, so);
  std::optional<visual::Renderer> renderer;
  try {
    output.title = "drivesim-visual: " + scenario_file->filename().string();
    renderer.emplace(scene, db, cam, env, output);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "drivesim-visual: %s\n", e.what());
    return 1;
  }
  if (!quiet) {
    std::fprintf(
        stderr,
        "drivesim-visual: %s; %s; scene %zu triangles (%zu objects, %zu markings), %d×%d "
        "px × %d channel(s), %.0f°×%.0f°, %s%s, set-up %.2f s\n",
        renderer->gl_renderer().c_str(), renderer->output_name().c_str(),
        scene.world.indices.size() / 3, scene.objects, scene.markings, cam.width_px, cam.height_px,
        cam.channels, cam.fov_h_deg, cam.fov_v_deg, env.night ? "night" : "day",
        env.fog_visibility_m > 0
            ? (", fog " + std::to_string(static_cast<int>(env.fog_visibility_m)) + " m").c_str()
            : "",
        now_s() - t_setup);
  }
  if (out_dir) {
    std::error_code ec;
    fs::create_directories(*out_dir, ec);
    if (ec) {
      std::fprintf(stderr, "drivesim-visual: cannot create %s: %s\n", out_dir->c_str(),
                   ec.message().c_str());
      return 1;
    }
  }
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sa.sa_flags = SA_RESETHAND;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  visual::TimingHistogram render_hist, age_hist;
  auto frame_name = [&](std::size_t k) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%05zu.png", k);
    return *out_dir / name;
  };
  auto write_hist = [&]() {
    if (!histogram_file) return;
    std::ofstream h(*histogram_file);
    h << render_hist.report("render time", true) << age_hist.report("state age at display", true);
  };

  if (!live) {
    visual::PoseTrack track;
    try {
      track = visual::read_pose_track(*telemetry_file);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "drivesim-visual: %s\n", e.what());
      return 1;
    }
    // A run from the simulation start (first row within a tick or two of 0) renders from 0.
    double t0 = track.start_s() < 0.05 ? 0.0 : track.start_s();
    if (from_s >= 0) t0 = from_s;
    double t1 = track.end_s();
    if (duration_s > 0) t1 = std::min(t1, t0 + duration_s);
    const auto frames =
        static_cast<std::size_t>(std::max(0.0, std::floor((t1 - t0) * fps + 1e-9)) + 1);
    std::size_t cursor = 0;
    double render_total = 0, png_total = 0;
    const double wall0 = now_s();
    std::size_t k = 0;
    bool closed = false;
    for (; k < frames && !g_stop.load(); ++k) {
      if (renderer->window_closed()) {
        closed = true;
        break;
      }
      const double t = t0 + static_cast<double>(k) / fps;
      const visual::Pose pose = track.at(t, cursor);
      const double a = now_s();
      const visual::Image& img = renderer->render(pose, t);
      const double b = now_s();
      try {
        visual::write_png(frame_name(k), img);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "drivesim-visual: %s\n", e.what());
        return 1;
      }
      const double c2 = now_s();
      render_total += b - a;
      png_total += c2 - b;
      render_hist.add(1e3 * (b - a));
      if (!quiet &&
          (k % static_cast<std::size_t>(std::max(1.0, fps * 2)) == 0 || k + 1 == frames)) {
        std::fprintf(stderr, "  frame %zu/%zu  t %.2f s  x %.1f y %.1f m  %.1f frames/s\n", k + 1,
                     frames, t, pose.x_m, pose.y_m,
                     static_cast<double>(k + 1) / std::max(1e-9, c2 - wall0));
      }
    }
    const double wall = now_s() - wall0;
    bool video = false;
    std::string video_note = "no ffmpeg: PNG frames only";
    if (no_video) video_note = "--no-video: PNG frames only";
    if (!no_video && k > 0 && have_ffmpeg()) {
      const fs::path mp4 = *out_dir / "run.mp4";
      char fr[32];
      std::snprintf(fr, sizeof fr, "%g", fps);
      const std::string cmd =
          "ffmpeg -y -loglevel error -framerate " + std::string(fr) + " -i '" +
          (*out_dir / "frame_%05d.png").string() +
          "' -c:v libx264 -pix_fmt yuv420p -vf 'pad=ceil(iw/2)*2:ceil(ih/2)*2' '" + mp4.string() +
          "'";
      video = std::system(cmd.c_str()) == 0;
      video_note = video ? "video " + mp4.string() : "ffmpeg failed: PNG frames only";
    }
    std::string shown;
    if (renderer->on_screen()) {
      shown = "; presented " + std::to_string(renderer->presented()) + " frames in the " +
              renderer->output_name() + (closed ? " (window closed)" : "");
    }
    std::printf(
        "drivesim-visual: %zu frames (%.2f … %.2f s at %g fps) to %s; %s%s\n"
        "  render %.1f frames/s (%.2f ms/frame), PNG %.2f ms/frame, wall %.2f s\n%s",
        k, t0, t0 + static_cast<double>(k ? k - 1 : 0) / fps, fps, out_dir->c_str(),
        video_note.c_str(), shown.c_str(), static_cast<double>(k) / std::max(1e-9, render_total),
        1e3 * render_total / static_cast<double>(std::max<std::size_t>(k, 1)),
        1e3 * png_total / static_cast<double>(std::max<std::size_t>(k, 1)), wall,
        render_hist.report("render time", false).c_str());
    write_hist();
    return g_stop.load() || closed ? 1 : 0;
  }

  // Live mode.
  std::unique_ptr<dds::VehicleStateSource> src;
  try {
    source.instance = instance;
    source.wait_s = wait_s;
    src = dds::make_state_source(source, !quiet);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "drivesim-visual: %s\n", e.what());
    return 1;
  }
  if (!quiet)
    std::fprintf(stderr, "drivesim-visual: vehicle state from %s\n", src->describe().c_str());
  visual::LiveOptions lo;
  if (source.kind == dds::StateSourceKind::kDds)
    lo.first_state_wait_s = wait_s;  // no segment to wait for
  lo.fps = fps;
  lo.duration_s = duration_s;
  lo.predict = predict_on;
  lo.display_latency_s = display_latency_ms >= 0 ? 1e-3 * display_latency_ms : -1;
  lo.stop = &g_stop;
  std::size_t saved = 0;
  bool save_failed = false;
  const auto every = static_cast<std::uint64_t>(std::max(1.0, fps * 2));
  std::uint64_t n = 0;
  bool closed = false;
  lo.on_frame = [&](const visual::LiveFrame& f, const visual::Image& img) {
    if (renderer->window_closed()) {
      closed = true;
      g_stop.store(true);
    }
    if (out_dir && !save_failed) {
      try {
        visual::write_png(frame_name(saved++), img);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "drivesim-visual: %s\n", e.what());
        save_failed = true;
        g_stop.store(true);
      }
    }
    if (!quiet && ++n % every == 0) {
      std::fprintf(stderr,
                   "  frame %llu  tick %llu  x %.1f y %.1f m  state age %.1f ms  lead %.1f ms  "
                   "render %.1f ms\n",
                   static_cast<unsigned long long>(n),
                   static_cast<unsigned long long>(f.state.tick), f.drawn.x_m, f.drawn.y_m,
                   1e3 * f.state_age_s, 1e3 * f.lead_s, 1e3 * f.render_s);
    }
  };
  const visual::LiveSummary sum = visual::render_live(*renderer, *src, lo);
  render_hist = sum.render_ms;
  age_hist = sum.age_at_display_ms;
  std::printf(
      "drivesim-visual live: %llu frames in %.2f s (%.1f frames/s, display rate %g; %llu late), "
      "%llu repeated states, %llu busy reads; prediction %s (mean lead %.1f ms); ended: %s%s%s\n"
      "%s%s",
      static_cast<unsigned long long>(sum.frames), sum.wall_s,
      static_cast<double>(sum.frames) / std::max(1e-9, sum.wall_s), fps,
      static_cast<unsigned long long>(sum.late_frames),
      static_cast<unsigned long long>(sum.repeated_states),
      static_cast<unsigned long long>(sum.busy_reads), predict_on ? "on" : "off", sum.mean_lead_ms,
      visual::live_end_name(sum.end), closed ? " (the window was closed)" : "",
      renderer->on_screen() ? ("; presented " + std::to_string(renderer->presented()) +
                               " frames in the " + renderer->output_name())
                                  .c_str()
                            : "",
      render_hist.report("render time", false).c_str(),
      age_hist.report("state age at display", false).c_str());
  write_hist();
  if (save_failed) return 1;
  return sum.end == visual::LiveEnd::kNoState ? 1 : 0;
}
