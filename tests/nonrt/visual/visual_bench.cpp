// Frames per second of drivesim-visual's renderer on this machine (llvmpipe without a GPU):
// the ISO 3888-1 scene (28 cones, markings, ground) by day, at night in fog, and the demo road
// with its trees, 1280×720 and the default 640×480, driving along the track.
// Run: build/bin/visual_bench (figures in docs/visual.md). A timing report, never a test.

#include <benchmark/benchmark.h>

#include <memory>

#include "drivesim/visual/renderer.hpp"
#include "visual_test_support.hpp"

namespace {

using namespace drivesim;

void render_loop(benchmark::State& state, const char* scenario, int w, int h, bool night,
                 double fog, int msaa = 0) {
  const visual::VisualDatabase db = visual::test::shipped_database();
  const driver::Scenario s = visual::test::shipped_scenario(scenario);
  const visual::SceneModel sc = visual::build_scene(s, db);
  visual::CameraConfig cam = db.camera;
  cam.width_px = w;
  cam.height_px = h;
  cam.msaa_samples = msaa;
  visual::Environment env;
  env.night = night;
  env.fog_visibility_m = fog;
  std::string why;
  auto r = visual::test::make_renderer(sc, db, cam, env, why);
  if (!r) {
    state.SkipWithError(why.c_str());
    return;
  }
  visual::Pose p{150, 0, 0.58, 0, 0, 0};
  r->render(p, 0);  // shader compilation
  for (auto _ : state) {
    p.x_m += 0.8;
    if (p.x_m > 400) p.x_m = 150;
    benchmark::DoNotOptimize(r->render(p, 0).rgb.data());
  }
  state.counters["fps"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["triangles"] = static_cast<double>(sc.world.indices.size() / 3);
}

void BM_Iso3888Day_1280x720(benchmark::State& s) {
  render_loop(s, "iso3888-1-double-lane-change.toml", 1280, 720, false, 0);
}
void BM_Iso3888NightFog_1280x720(benchmark::State& s) {
  render_loop(s, "iso3888-1-double-lane-change.toml", 1280, 720, true, 120);
}
void BM_DemoDay_1280x720(benchmark::State& s) { render_loop(s, "demo.toml", 1280, 720, false, 0); }
void BM_Iso3888Day_640x480(benchmark::State& s) {
  render_loop(s, "iso3888-1-double-lane-change.toml", 640, 480, false, 0);
}
void BM_Iso3888Day_1280x720_Msaa4(benchmark::State& s) {
  render_loop(s, "iso3888-1-double-lane-change.toml", 1280, 720, false, 0, 4);
}
BENCHMARK(BM_Iso3888Day_1280x720)->Unit(benchmark::kMillisecond)->MinTime(3.0)->UseRealTime();
BENCHMARK(BM_Iso3888NightFog_1280x720)->Unit(benchmark::kMillisecond)->MinTime(3.0)->UseRealTime();
BENCHMARK(BM_DemoDay_1280x720)->Unit(benchmark::kMillisecond)->MinTime(3.0)->UseRealTime();
BENCHMARK(BM_Iso3888Day_640x480)->Unit(benchmark::kMillisecond)->MinTime(3.0)->UseRealTime();
BENCHMARK(BM_Iso3888Day_1280x720_Msaa4)->Unit(benchmark::kMillisecond)->MinTime(3.0)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
