// Live mode against an in-process stand-in for the core (a segment this test creates and
// writes from a thread, like a core publishing its state): the frames follow the published
// state, and transport-delay compensation lowers the error of the drawn pose against the true
// pose at display time.

#include "drivesim/visual/live.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <string>
#include <thread>

#include "drivesim/shm/core_segment.hpp"
#include "visual_test_support.hpp"

namespace drivesim::visual {
namespace {

struct FakeCore {
  explicit FakeCore(const std::string& tag)
      : seg(shm::Segment::create(shm::core_segment_name("vis" + tag + std::to_string(::getpid())),
                                 shm::kCoreMagic, shm::kLayoutVersion, sizeof(shm::CoreSegment))) {
    cs().driver_input.init(shm::OverflowPolicy::kOverwriteOldest);
    cs().telemetry.init(shm::OverflowPolicy::kOverwriteOldest);
    cs().vehicle_state.init();
    start_s = monotonic_s();
    cs().status.start_time_ns.store(static_cast<std::int64_t>(std::llround(start_s * 1e9)));
    cs().status.run_state.store(static_cast<std::uint32_t>(shm::CoreRunState::kRunning));
    seg.mark_ready();
  }
  ~FakeCore() {
    done.store(true);
    if (writer.joinable()) writer.join();
    shm::Segment::unlink(seg.name());
  }
  shm::CoreSegment& cs() { return seg.as<shm::CoreSegment>(); }
  // The truth: 20 m/s along X, accelerating at 2 m/s², from the segment's start time.
  static double x_at(double t) { return 20 * t + t * t; }
  // Publishes the state every `every_s` (a slow publisher makes old states: the delay to hide).
  void run(double every_s) {
    writer = std::thread([this, every_s] {
      std::uint64_t tick = 0;
      while (!done.load()) {
        const double t = monotonic_s() - start_s;
        shm::VehicleState v{};
        v.tick = tick++;
        v.sim_time_ns = static_cast<std::int64_t>(std::llround(t * 1e9));
        v.x_m = x_at(t);
        v.z_m = 0.58;
        v.vx_mps = 20 + 2 * t;
        v.ax_mps2 = 2;
        cs().vehicle_state.store(v);
        std::this_thread::sleep_for(std::chrono::duration<double>(every_s));
      }
    });
  }
  shm::Segment seg;
  double start_s = 0;
  std::atomic<bool> done{false};
  std::thread writer;
};

struct LiveRun {
  LiveSummary sum;
  double mean_error_m = 0;
};

LiveRun run_live(bool predict, std::string& why) {
  const VisualDatabase db = test::shipped_database();
  const SceneModel sc = build_scene(test::shipped_scenario("demo.toml"), db);
  auto r = test::make_renderer(sc, db, test::test_camera(64, 48), Environment{}, why);
  LiveRun out;
  if (!r) return out;
  FakeCore core(predict ? "p" : "n");
  core.run(0.025);
  LiveOptions o;
  o.fps = 30;
  o.duration_s = 1.5;
  o.predict = predict;
  double err = 0;
  o.on_frame = [&](const LiveFrame& f, const Image&) {
    err += std::abs(f.drawn.x_m - FakeCore::x_at(f.display_time_s - core.start_s));
  };
  out.sum = render_live(*r, core.seg, o);
  out.mean_error_m = out.sum.frames ? err / static_cast<double>(out.sum.frames) : 0;
  return out;
}

TEST(Live, PredictionLowersThePoseErrorAtDisplayTime) {
  std::string why;
  const LiveRun held = run_live(false, why);
  if (!why.empty()) GTEST_SKIP() << "no EGL display can be created: " << why;
  const LiveRun pred = run_live(true, why);
  std::printf(
      "live, state every 25 ms, 30 fps: %llu frames; error at display held %.3f m, "
      "predicted %.3f m (mean lead %.1f ms)\n%s",
      static_cast<unsigned long long>(pred.sum.frames), held.mean_error_m, pred.mean_error_m,
      pred.sum.mean_lead_ms,
      pred.sum.age_at_display_ms.report("state age at display", false).c_str());
  EXPECT_EQ(held.sum.end, LiveEnd::kDuration);
  EXPECT_GT(held.sum.frames, 10u);
  EXPECT_GT(pred.sum.frames, 10u);
  EXPECT_GT(held.mean_error_m, 0.3);  // ~45 ms of delay at 20 m/s
  EXPECT_LT(pred.mean_error_m,
            0.5 * held.mean_error_m);  // typically 0.05 of it; margin for a loaded host
  EXPECT_EQ(pred.sum.render_ms.count(), pred.sum.frames);
  EXPECT_GT(pred.sum.age_at_display_ms.mean_ms(), 33.0);  // at least the display latency
}

TEST(Live, EndsWhenTheCoreStops) {
  const VisualDatabase db = test::shipped_database();
  const SceneModel sc = build_scene(test::scenario(""), db);
  std::string why;
  auto r = test::make_renderer(sc, db, test::test_camera(32, 24), Environment{}, why);
  if (!r) GTEST_SKIP() << "no EGL display can be created: " << why;
  FakeCore core("s");
  core.run(0.005);
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    core.cs().status.run_state.store(static_cast<std::uint32_t>(shm::CoreRunState::kStopped));
  });
  LiveOptions o;
  o.fps = 50;
  o.duration_s = 10;
  const LiveSummary s = render_live(*r, core.seg, o);
  stopper.join();
  EXPECT_EQ(s.end, LiveEnd::kCoreStopped);
  EXPECT_GT(s.frames, 3u);
  EXPECT_LT(s.wall_s, 5.0);
}

}  // namespace
}  // namespace drivesim::visual
