#include "visual_test_support.hpp"

namespace drivesim::visual::test {

std::filesystem::path source_dir() { return DRIVESIM_SOURCE_DIR; }

VisualDatabase shipped_database() {
  return load_database(source_dir() / "config/visual/visual.toml");
}

driver::Scenario scenario(const std::string& body) {
  const std::string text = "[scenario]\nname = \"test\"\nduration_s = 1.0\n" + body +
                           "\n[driver]\nkind = \"script\"\n[[driver.point]]\nt_s = 0.0\n";
  return driver::parse_scenario(text, "test.toml");
}

driver::Scenario shipped_scenario(const std::string& name) {
  return driver::load_scenario(source_dir() / "config/scenarios" / name);
}

CameraConfig test_camera(int w, int h) {
  CameraConfig c;
  c.width_px = w;
  c.height_px = h;
  c.eye_m = {0, 0, 1.2};
  return c;
}

std::unique_ptr<Renderer> make_renderer(const SceneModel& scene, const VisualDatabase& db,
                                        const CameraConfig& cam, const Environment& env,
                                        std::string& why) {
  try {
    return std::make_unique<Renderer>(scene, db, cam, env);
  } catch (const EglUnavailable& e) {
    why = e.what();
    return nullptr;
  }
}

double mean_luma(const Image& img, int x0, int x1, int y0, int y1) {
  double s = 0;
  int n = 0;
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x < x1; ++x) {
      s += img.luma(x, y);
      ++n;
    }
  }
  return n ? s / n : 0;
}

}  // namespace drivesim::visual::test
