// Cost per call of the road queries the vehicle models and the virtual driver make every tick:
// Road::surface (one per wheel), Road::project, Road::pose_at and Road::point_at (the driver's
// path points, position only), each
// walking along a shipped scenario's road by one tick's travel at 80 km/h (22.2 mm) with its hint
// kept, as in a run. Roads: ISO 3888-1 (straights), city stop-and-go (arcs and clothoids),
// ISO 4138 (one arc of several laps). Run: build/bin/road_queries_bench (docs/performance.md).

#include <benchmark/benchmark.h>

#include <cmath>
#include <string>

#include "drivesim/driver/scenario.hpp"

namespace {

using namespace drivesim;

const road::Road& road_of(int which) {
  static const char* const kFiles[] = {"iso3888-1-double-lane-change.toml",
                                       "city-stop-and-go.toml", "iso4138-steady-state.toml"};
  static const driver::Scenario s[] = {
      driver::load_scenario(std::string(DRIVESIM_SOURCE_DIR "/config/scenarios/") + kFiles[0]),
      driver::load_scenario(std::string(DRIVESIM_SOURCE_DIR "/config/scenarios/") + kFiles[1]),
      driver::load_scenario(std::string(DRIVESIM_SOURCE_DIR "/config/scenarios/") + kFiles[2])};
  return s[which].road;
}

constexpr double kStep = 80.0 / 3.6 * 1e-3;  // one 1 ms tick at 80 km/h [m]
constexpr double kOffset = 0.8;              // a wheel's distance from the reference line [m]

// The station wraps before the road's end so every query stays on the road.
double next_s(const road::Road& r, double s) {
  s += kStep;
  return s > r.length_m() - 1.0 ? 1.0 : s;
}

void BM_Surface(benchmark::State& st) {
  const road::Road& r = road_of(static_cast<int>(st.range(0)));
  road::RoadHint walk, hint;
  double s = 1.0;
  for (auto _ : st) {
    const road::RoadPose p = r.pose_at(s, kOffset, walk);  // where the wheel is (not timed apart)
    benchmark::DoNotOptimize(r.surface(p.x_m, p.y_m, hint));
    s = next_s(r, s);
  }
}

void BM_Project(benchmark::State& st) {
  const road::Road& r = road_of(static_cast<int>(st.range(0)));
  road::RoadHint walk, hint;
  double s = 1.0;
  for (auto _ : st) {
    const road::RoadPose p = r.pose_at(s, kOffset, walk);
    benchmark::DoNotOptimize(r.project(p.x_m, p.y_m, hint));
    s = next_s(r, s);
  }
}

void BM_PoseAt(benchmark::State& st) {
  const road::Road& r = road_of(static_cast<int>(st.range(0)));
  road::RoadHint hint;
  double s = 1.0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(r.pose_at(s, kOffset, hint));
    s = next_s(r, s);
  }
}

void BM_PointAt(benchmark::State& st) {
  const road::Road& r = road_of(static_cast<int>(st.range(0)));
  road::RoadHint hint;
  double s = 1.0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(r.point_at(s, kOffset, hint));
    s = next_s(r, s);
  }
}

// Arg: 0 ISO 3888-1, 1 city stop-and-go, 2 ISO 4138. The surface and project rows include one
// pose_at (to place the query point); subtract BM_PoseAt's row for the query alone.
BENCHMARK(BM_Surface)->Arg(0)->Arg(1)->Arg(2);
BENCHMARK(BM_Project)->Arg(0)->Arg(1)->Arg(2);
BENCHMARK(BM_PoseAt)->Arg(0)->Arg(1)->Arg(2);
BENCHMARK(BM_PointAt)->Arg(0)->Arg(1)->Arg(2);

}  // namespace

BENCHMARK_MAIN();
