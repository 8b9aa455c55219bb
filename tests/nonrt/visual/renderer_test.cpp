// The renderer on Mesa (llvmpipe here): property tests that need no golden image — the horizon
// row follows the camera pitch, the road's centre line sits where the camera's lateral offset
// puts it, fog lowers the contrast of far objects more than of near ones, night darkens the sky
// and the headlights light the road — and small golden frames compared with a tolerance.
// Every test skips (with the reason) only when no EGL display can be created at all.

#include "drivesim/visual/renderer.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>

#include "visual_test_support.hpp"

namespace drivesim::visual {
namespace {

namespace fs = std::filesystem;
constexpr double kDeg = std::numbers::pi / 180;

SceneOptions bare() {
  SceneOptions o;
  o.hood = false;
  return o;
}

// First row from the top in column x that shows ground (green above blue), or -1.
int horizon_row(const Image& img, int x) {
  for (int y = 0; y < img.height; ++y) {
    const std::uint8_t* p = img.at(x, y);
    if (p[1] > p[2]) return y;
  }
  return -1;
}

TEST(Renderer, HorizonRowFollowsThePitch) {
  const VisualDatabase db = test::shipped_database();
  const SceneModel sc = build_scene(test::scenario(""), db, bare());  // the flat plane
  const CameraConfig cam = test::test_camera();
  DRIVESIM_RENDERER_OR_SKIP(r, sc, db, cam, Environment{});
  const double f = cam.focal_y_px();
  for (double theta_deg : {0.0, 2.0, 5.0, -3.0}) {
    Pose p;
    p.pitch_rad = theta_deg * kDeg;  // nose down: the horizon moves up
    const Image& img = r->render(p, 0);
    const double expected = 0.5 * cam.height_px - f * std::tan(theta_deg * kDeg);
    for (int x : {40, cam.width_px / 2, cam.width_px - 40}) {
      const int row = horizon_row(img, x);
      EXPECT_NEAR(row, expected, 1.5) << "pitch " << theta_deg << " deg, column " << x;
    }
  }
}

TEST(Renderer, HorizonTiltsWithRoll) {
  const VisualDatabase db = test::shipped_database();
  const SceneModel sc = build_scene(test::scenario(""), db, bare());
  const CameraConfig cam = test::test_camera();
  DRIVESIM_RENDERER_OR_SKIP(r, sc, db, cam, Environment{});
  Pose p;
  p.roll_rad = 4 * kDeg;  // right side down: the horizon drops on the left of the image
  const Image& img = r->render(p, 0);
  const int xl = 40, xr = cam.width_px - 40;
  const double slope = (horizon_row(img, xl) - horizon_row(img, xr)) / double(xr - xl);
  // Right side down rolls the view clockwise: the horizon rises towards the right.
  EXPECT_NEAR(slope, std::tan(4 * kDeg) * cam.focal_y_px() / cam.focal_x_px(), 0.01);
}

// A straight road along +X with only a solid centre line on the reference line (y = 0).
const char* kCentreLineRoad = R"(
[road]
lanes = 2
edge_marking = "none"
lane_marking = "none"
centre_marking = "solid"
[road.start]
x_m = -100.0
[[road.segment]]
kind = "straight"
length_m = 1000.0
)";

TEST(Renderer, RoadCentreColumnMatchesTheLateralOffset) {
  const VisualDatabase db = test::shipped_database();
  const SceneModel sc = build_scene(test::scenario(kCentreLineRoad), db, bare());
  const CameraConfig cam = test::test_camera();
  DRIVESIM_RENDERER_OR_SKIP(r, sc, db, cam, Environment{});
  const double fx = cam.focal_x_px(), fy = cam.focal_y_px();
  const double h = 1.2 - 0.01;  // eye above the paint
  for (double d : {-2.5, -1.0, 0.0, 1.75, 3.0}) {
    Pose p;
    p.y_m = d;  // the camera d metres left of the centre line
    const Image& img = r->render(p, 0);
    for (int row : {150, 170, 200}) {
      const double dist = fy * h / (row + 0.5 - 0.5 * cam.height_px);  // ground distance of the row
      const double expected = 0.5 * cam.width_px + fx * d / dist;
      if (expected < 5 || expected > cam.width_px - 5) continue;  // outside the view
      double sum = 0, n = 0;
      for (int x = 0; x < img.width; ++x) {
        if (img.luma(x, row) > 150) {
          sum += x + 0.5;
          n += 1;
        }
      }
      ASSERT_GT(n, 0) << "no paint in row " << row << " at offset " << d;
      EXPECT_NEAR(sum / n, expected, 1.0) << "offset " << d << " m, row " << row;
    }
  }
}

// On a steady 10 % grade, a car pitched with the road (nose up by atan 0.1) sees the road as on
// the flat: the centre line lands in the same columns as the pinhole model says for a level road.
TEST(Renderer, GradedRoadFromAPitchedCarLooksLevel) {
  std::string road = kCentreLineRoad;
  road.replace(road.find("[road]\n"), 7, "[road]\ngrade_pct = 10.0\n");
  const driver::Scenario s = test::scenario(road);
  const VisualDatabase db = test::shipped_database();
  const SceneModel sc = build_scene(s, db, bare());
  const CameraConfig cam = test::test_camera();
  DRIVESIM_RENDERER_OR_SKIP(r, sc, db, cam, Environment{});
  const double fx = cam.focal_x_px(), fy = cam.focal_y_px();
  const double theta = std::atan(0.1);
  for (double d : {-1.0, 1.75}) {
    road::RoadHint hint;
    Pose p;
    p.x_m = 0;  // station 100 (the road starts at x = -100)
    p.y_m = d;
    p.z_m = s.road.height(100.0, d, hint);
    p.pitch_rad = -theta;  // nose up the hill
    const Image& img = r->render(p, 0);
    for (int row : {150, 170}) {
      // Along the slope, the distance of the row's ground point for an eye 1.2 m off the surface.
      const double dist = fy * 1.2 / (row + 0.5 - 0.5 * cam.height_px);
      const double expected = 0.5 * cam.width_px + fx * d / dist;
      double sum = 0, n = 0;
      for (int x = 0; x < img.width; ++x) {
        if (img.luma(x, row) > 150) {
          sum += x + 0.5;
          n += 1;
        }
      }
      ASSERT_GT(n, 0) << "no paint in row " << row << " at offset " << d;
      EXPECT_NEAR(sum / n, expected, 1.0) << "offset " << d << " m, row " << row;
    }
  }
}

// Sum of |luma difference| between a scene with one tree and the same scene without it.
double object_contrast(const char* road, double fog_m) {
  const VisualDatabase db = test::shipped_database();
  const driver::Scenario s = test::scenario(road);
  SceneOptions without = bare();
  without.objects = false;
  const SceneModel with_tree = build_scene(s, db, bare());
  const SceneModel no_tree = build_scene(s, db, without);
  const CameraConfig cam = test::test_camera();
  Environment env;
  env.fog_visibility_m = fog_m;
  std::string why;
  auto a = test::make_renderer(with_tree, db, cam, env, why);
  if (!a) return -1;
  const Image ia = a->render(Pose{}, 0);
  a.reset();
  auto b = test::make_renderer(no_tree, db, cam, env, why);
  const Image& ib = b->render(Pose{}, 0);
  double sum = 0;
  for (int y = 0; y < ia.height; ++y) {
    for (int x = 0; x < ia.width; ++x) sum += std::abs(ia.luma(x, y) - ib.luma(x, y));
  }
  return sum;
}

const char* kNearTree = R"(
[road]
[[road.segment]]
kind = "straight"
length_m = 500.0
[[road.object]]
kind = "tree"
s_m = 25.0
offset_m = 6.0
)";
const char* kFarTree = R"(
[road]
[[road.segment]]
kind = "straight"
length_m = 500.0
[[road.object]]
kind = "tree"
s_m = 120.0
offset_m = 6.0
)";

TEST(Renderer, FogReducesTheContrastOfFarObjects) {
  const double near_clear = object_contrast(kNearTree, 0);
  if (near_clear < 0) GTEST_SKIP() << "no EGL display can be created";
  const double near_fog = object_contrast(kNearTree, 150);
  const double far_clear = object_contrast(kFarTree, 0);
  const double far_fog = object_contrast(kFarTree, 150);
  const double near_ratio = near_fog / near_clear, far_ratio = far_fog / far_clear;
  std::printf(
      "tree contrast kept by 150 m fog: at 25 m %.2f, at 120 m %.2f "
      "(Koschmieder exp(-3d/V): %.2f, %.2f)\n",
      near_ratio, far_ratio, std::exp(-3 * 25 / 150.0), std::exp(-3 * 120 / 150.0));
  EXPECT_GT(far_clear, 0);
  EXPECT_LT(far_ratio, 0.25);
  EXPECT_GT(near_ratio, 0.35);
  EXPECT_LT(far_ratio, near_ratio);
}

TEST(Renderer, NightDarkensTheSkyAndTheHeadlightsLightTheRoad) {
  VisualDatabase db = test::shipped_database();
  const char* road = "[road]\n[[road.segment]]\nkind = \"straight\"\nlength_m = 500.0\n";
  const SceneModel sc = build_scene(test::scenario(road), db, bare());
  const CameraConfig cam = test::test_camera();
  Environment night;
  night.night = true;
  CameraConfig cam_cg = cam;
  cam_cg.eye_m.z() = 1.2 - 0.58;  // the CG 0.58 m above the road, so the lamps are 0.68 m up
  const Pose on_road{0, 0, 0.58, 0, 0, 0};
  DRIVESIM_RENDERER_OR_SKIP(r, sc, db, cam_cg, Environment{});
  const Image day_img = r->render(on_road, 0);
  r->set_environment(night);
  const Image night_img = r->render(on_road, 0);
  const int w = cam.width_px;
  const double sky_day = test::mean_luma(day_img, 0, w, 0, 40);
  const double sky_night = test::mean_luma(night_img, 0, w, 0, 40);
  // The road 8 … 15 m ahead (rows from the ground distance), between the lane lines.
  const double fy = cam.focal_y_px();
  const int y0 = static_cast<int>(0.5 * cam.height_px + fy * 1.2 / 15),
            y1 = static_cast<int>(0.5 * cam.height_px + fy * 1.2 / 8);
  const double road_night = test::mean_luma(night_img, w / 2 - 20, w / 2 + 20, y0, y1);
  db.headlights.intensity = 0;
  DRIVESIM_RENDERER_OR_SKIP(dark, sc, db, cam_cg, night);
  const Image& no_lamps = dark->render(on_road, 0);
  const double road_no_lamps = test::mean_luma(no_lamps, w / 2 - 20, w / 2 + 20, y0, y1);
  std::printf("sky luma day %.1f night %.1f; road 8-15 m ahead at night: lamps %.1f, none %.1f\n",
              sky_day, sky_night, road_night, road_no_lamps);
  EXPECT_LT(sky_night, 0.15 * sky_day);
  EXPECT_GT(road_night, 4 * road_no_lamps);
  EXPECT_GT(road_night, 25.0);
}

TEST(Renderer, MultipleChannelsTileSideBySide) {
  const VisualDatabase db = test::shipped_database();
  const SceneModel sc = build_scene(test::scenario(kCentreLineRoad), db, bare());
  CameraConfig cam = test::test_camera(96, 64);
  cam.channels = 3;
  DRIVESIM_RENDERER_OR_SKIP(r, sc, db, cam, Environment{});
  const Image& img = r->render(Pose{}, 0);
  EXPECT_EQ(img.width, 3 * 96);
  // Only the middle channel looks along the road: its centre line is in the middle tile.
  int paint_left = 0, paint_mid = 0;
  for (int y = 40; y < 64; ++y) {
    for (int x = 0; x < 96; ++x) paint_left += img.luma(x, y) > 150;
    for (int x = 96; x < 192; ++x) paint_mid += img.luma(x, y) > 150;
  }
  EXPECT_GT(paint_mid, 5);
  EXPECT_EQ(paint_left, 0);
}

// Multisampling smooths edges without moving anything: the frame stays close to the plain one,
// and the paint's edges gain intermediate shades.
TEST(Renderer, MultisamplingSmoothsEdgesOnly) {
  const VisualDatabase db = test::shipped_database();
  const SceneModel sc = build_scene(test::scenario(kCentreLineRoad), db, bare());
  CameraConfig cam = test::test_camera();
  DRIVESIM_RENDERER_OR_SKIP(plain, sc, db, cam, Environment{});
  const Pose p{0, 1.0, 0, 0, 0, 0};
  const Image a = plain->render(p, 0);
  plain.reset();
  cam.msaa_samples = 4;
  DRIVESIM_RENDERER_OR_SKIP(ms, sc, db, cam, Environment{});
  const Image& b = ms->render(p, 0);
  const ImageDiff d = compare(a, b, 24);
  EXPECT_LT(d.mean_abs, 2.0);
  EXPECT_GT(d.max_abs, 0);
  // Shades between asphalt (< 90) and paint (> 150) along rows crossing the centre line.
  auto mid_tones = [](const Image& img) {
    int n = 0;
    for (int y = 140; y < 230; ++y) {
      for (int x = 0; x < img.width; ++x) {
        const double l = img.luma(x, y);
        n += l > 100 && l < 140;
      }
    }
    return n;
  };
  EXPECT_GT(mid_tones(b), mid_tones(a) + 20);
}

// Mean square difference of horizontal neighbours (the high-frequency detail) over a patch.
double neighbour_detail(const Image& img, int x0, int x1, int y0, int y1) {
  double sum = 0, n = 0;
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x + 1 < x1; ++x) {
      const double d = img.luma(x + 1, y) - img.luma(x, y);
      sum += d * d;
      n += 1;
    }
  }
  return sum / n;
}

// Luma variance over a patch.
double luma_variance(const Image& img, int x0, int x1, int y0, int y1) {
  const double m = test::mean_luma(img, x0, x1, y0, y1);
  double sum = 0, n = 0;
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x < x1; ++x) {
      sum += (img.luma(x, y) - m) * (img.luma(x, y) - m);
      n += 1;
    }
  }
  return sum / n;
}

// The grass texture (config/visual/textures/grass.png) puts detail on the ground: looking away
// from the road at the ground 2–8 m off, the pixels vary far more than with a flat colour (the
// same database with a uniform 2×2 grass texture), while the mean stays the manifest's colour.
TEST(Renderer, GroundTextureAddsDetail) {
  VisualDatabase db = test::shipped_database();
  db.terrain = Terrain{};  // level ground, so that only the texture differs
  ASSERT_TRUE(db.grass_texture.present());
  VisualDatabase flat = db;
  flat.grass_texture.image.width = flat.grass_texture.image.height = 2;
  flat.grass_texture.image.rgb.assign(12, 128);
  flat.grass_texture.mean = {0.2158605f, 0.2158605f, 0.2158605f};  // sRGB 128, linear
  const driver::Scenario scen = test::scenario(kCentreLineRoad);
  const CameraConfig cam = test::test_camera();
  Pose p;
  p.y_m = 40;  // 40 m left of the road, looking further left, 20° down
  p.yaw_rad = 90 * kDeg;
  p.pitch_rad = 20 * kDeg;
  const int x0 = 40, x1 = 280, y0 = 140, y1 = 230;
  double detail[2], variance[2], mean[2];
  for (int k = 0; k < 2; ++k) {
    const VisualDatabase& d = k ? flat : db;
    const SceneModel sc = build_scene(scen, d, bare());
    DRIVESIM_RENDERER_OR_SKIP(r, sc, d, cam, Environment{});
    const Image& img = r->render(p, 0);
    detail[k] = neighbour_detail(img, x0, x1, y0, y1);
    variance[k] = luma_variance(img, x0, x1, y0, y1);
    mean[k] = test::mean_luma(img, x0, x1, y0, y1);
  }
  std::printf(
      "ground patch: neighbour detail %.2f vs flat %.2f, variance %.1f vs %.1f, mean %.1f vs "
      "%.1f\n",
      detail[0], detail[1], variance[0], variance[1], mean[0], mean[1]);
  EXPECT_GT(detail[0], 4.0);
  EXPECT_GT(detail[0], 10 * detail[1] + 1.0);
  EXPECT_GT(variance[0], 10 * variance[1] + 5.0);
  EXPECT_NEAR(mean[0], mean[1], 0.15 * mean[1]);  // the texture is divided by its mean
}

// Terrain from a file: a 40 m pyramid hill (a 3 × 3 grid, centre 1) 560 m away on the left
// raises the horizon where the camera looks at it, by about f_y·40/560 px, and not beside it.
TEST(Renderer, TerrainHillRaisesTheHorizon) {
  const fs::path dir = fs::temp_directory_path() / "drivesim_visual_terrain_test";
  fs::create_directories(dir);
  const fs::path csv = dir / "hill.csv";
  std::ofstream(csv) << "# a pyramid\n0, 0, 0\n0, 1, 0\n0, 0, 0\n";
  VisualDatabase hill = test::shipped_database();
  hill.terrain = read_terrain_csv(csv);
  hill.terrain.x_min = hill.terrain.y_min = 200;
  hill.terrain.x_max = hill.terrain.y_max = 600;  // the peak at (400, 400)
  hill.terrain.height_m = 40;
  VisualDatabase level = hill;
  level.terrain = Terrain{};
  const driver::Scenario scen = test::scenario(kCentreLineRoad);
  const CameraConfig cam = test::test_camera();
  Pose p;
  p.yaw_rad = 45 * kDeg;  // towards the peak
  int rows[2][3];
  const int cols[3] = {3, cam.width_px / 2, cam.width_px - 4};
  for (int k = 0; k < 2; ++k) {
    const VisualDatabase& d = k ? level : hill;
    const SceneModel sc = build_scene(scen, d, bare());
    DRIVESIM_RENDERER_OR_SKIP(r, sc, d, cam, Environment{});
    const Image& img = r->render(p, 0);
    for (int c = 0; c < 3; ++c) rows[k][c] = horizon_row(img, cols[c]);
  }
  const double expected = cam.focal_y_px() * (40.0 - 1.2) / (400.0 * std::sqrt(2.0));
  std::printf("horizon row with the hill %d %d %d, level %d %d %d (expected raise %.1f px)\n",
              rows[0][0], rows[0][1], rows[0][2], rows[1][0], rows[1][1], rows[1][2], expected);
  EXPECT_NEAR(rows[1][1] - rows[0][1], expected, 3.0);  // at the peak
  EXPECT_LE(std::abs(rows[1][0] - rows[0][0]), 2);      // beside the hill: the level horizon
  EXPECT_LE(std::abs(rows[1][2] - rows[0][2]), 2);
}

// Golden frames: DRIVESIM_UPDATE_GOLDEN=1 rewrites them (check them by eye before committing).
struct GoldenCase {
  const char* name;
  const char* scenario;
  Pose pose;
  Environment env;
};

void check_golden(const GoldenCase& g) {
  const VisualDatabase db = test::shipped_database();
  const driver::Scenario s = test::shipped_scenario(g.scenario);
  const SceneModel sc = build_scene(s, db);
  CameraConfig cam = db.camera;
  cam.width_px = 160;
  cam.height_px = 120;
  DRIVESIM_RENDERER_OR_SKIP(r, sc, db, cam, g.env);
  const Image& img = r->render(g.pose, 0);
  const auto file =
      test::source_dir() / "tests/nonrt/visual/golden" / (std::string(g.name) + ".png");
  if (const char* u = std::getenv("DRIVESIM_UPDATE_GOLDEN"); u && *u == '1') {
    write_png(file, img);
    GTEST_SKIP() << "golden written: " << file;
  }
  ASSERT_TRUE(std::filesystem::exists(file))
      << file << " missing: run with DRIVESIM_UPDATE_GOLDEN=1";
  const Image golden = read_png(file);
  const ImageDiff d = compare(img, golden, 24);
  std::printf("%s: mean |diff| %.3f, %.3f %% of pixels off by > 24, max %d\n", g.name, d.mean_abs,
              100 * d.fraction_over, d.max_abs);
  if (d.mean_abs > 1.0 || d.fraction_over > 0.01) {
    write_png(std::filesystem::temp_directory_path() / (std::string(g.name) + "-actual.png"), img);
  }
  EXPECT_LT(d.mean_abs, 1.0) << g.name;
  EXPECT_LT(d.fraction_over, 0.01) << g.name;
}

TEST(Golden, DoubleLaneChangeByDay) {
  check_golden({"iso3888_day", "iso3888-1-double-lane-change.toml", Pose{230.0, 0.0, 0.58, 0, 0, 0},
                Environment{}});
}

TEST(Golden, DoubleLaneChangeByNightInFog) {
  check_golden({"iso3888_night_fog", "iso3888-1-double-lane-change.toml",
                Pose{240.0, 0.0, 0.58, 0, 0, 0}, Environment{120.0, true}});
}

TEST(Golden, DemoRoadWithTreesInFog) {
  check_golden(
      {"demo_fog", "demo.toml", Pose{20.0, 0.0, 0.58, 0, 0, 0.05}, Environment{200.0, false}});
}

}  // namespace
}  // namespace drivesim::visual
