#pragma once
// Shared helpers of the visual tests: the shipped database, scenarios from text, a renderer that
// skips the test when no EGL display exists, and image measurements.

#include <filesystem>
#include <memory>
#include <string>

#include "drivesim/driver/scenario.hpp"
#include "drivesim/visual/database.hpp"
#include "drivesim/visual/renderer.hpp"
#include "drivesim/visual/scene.hpp"

namespace drivesim::visual::test {

std::filesystem::path source_dir();
VisualDatabase shipped_database();
driver::Scenario scenario(const std::string& body);  // body: the [road]… part; header added
driver::Scenario shipped_scenario(const std::string& name);  // config/scenarios/NAME

// A camera for the property tests: 320×240, 42°×32°, the eye 1.2 m straight above the CG.
CameraConfig test_camera(int w = 320, int h = 240);

// nullptr when no EGL display can be made at all (the caller skips with `why`).
std::unique_ptr<Renderer> make_renderer(const SceneModel& scene, const VisualDatabase& db,
                                        const CameraConfig& cam, const Environment& env,
                                        std::string& why);

// Mean luma [0 … 255] over rows [y0, y1) and columns [x0, x1).
double mean_luma(const Image& img, int x0, int x1, int y0, int y1);

}  // namespace drivesim::visual::test

#define DRIVESIM_RENDERER_OR_SKIP(var, scene, db, cam, env)                           \
  std::string var##_why;                                                              \
  auto var = ::drivesim::visual::test::make_renderer(scene, db, cam, env, var##_why); \
  if (!var) GTEST_SKIP() << "no EGL display can be created: " << var##_why
