// The scene model follows the scenario's road: every paved vertex lies on the road surface
// (straights, clothoids, arcs, grade and cross-slope through road.pose_at), paint lies on the
// markings, and every road object (ISO 3888 cones included) is in the scene.

#include "drivesim/visual/scene.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "visual_test_support.hpp"

namespace drivesim::visual {
namespace {

const char* kCurvyRoad = R"(
[road]
lanes = 2
lane_width_m = 3.5
shoulder_m = 1.0
cross_slope_pct = -2.0
[[road.segment]]
kind = "straight"
length_m = 50.0
[[road.segment]]
kind = "clothoid"
length_m = 40.0
curvature_end_1pm = 0.02
[[road.segment]]
kind = "arc"
length_m = 60.0
curvature_1pm = 0.02
[[road.segment]]
kind = "clothoid"
length_m = 40.0
curvature_end_1pm = 0.0
[[road.segment]]
kind = "straight"
length_m = 100.0
[[road.grade]]
s_m = 60.0
grade_pct = 6.0
transition_m = 40.0
[[road.object]]
kind = "post"
s_m = 20.0
offset_m = 5.0
count = 10
spacing_m = 20.0
)";

TEST(Scene, PavedVerticesLieOnTheRoadSurface) {
  const driver::Scenario s = test::scenario(kCurvyRoad);
  const VisualDatabase db = test::shipped_database();
  const SceneModel sc = build_scene(s, db);
  const road::Road& road = s.road;
  std::size_t paved = 0, paint = 0;
  for (const Vertex& v : sc.world.vertices) {
    road::RoadHint hint;  // vertices come in any order: a global search each
    const auto m = static_cast<Material>(static_cast<int>(v.material + 0.5f));
    if (m != Material::kAsphalt && m != Material::kPaint) continue;
    const road::Projection p = road.project(v.pos[0], v.pos[1], hint);
    const double z = road.height(p.s_m, p.offset_m, hint);
    const double hw = road.half_width_at(p.s_m, hint) + road.shoulder_m();
    if (m == Material::kAsphalt) {
      ++paved;
      ASSERT_LE(std::abs(p.offset_m), hw + 1e-3) << "s " << p.s_m;
      ASSERT_NEAR(v.pos[2], z, 2e-3) << "s " << p.s_m << " d " << p.offset_m;
    } else {
      ++paint;
      ASSERT_NEAR(v.pos[2], z + 0.01, 2e-3) << "s " << p.s_m;
      bool on_marking = false;
      for (const road::Marking& mk : road.markings()) {
        on_marking |= std::abs(p.offset_m - mk.offset_m) <= 0.5 * mk.width_m + 1e-3;
      }
      ASSERT_TRUE(on_marking) << "paint at s " << p.s_m << " d " << p.offset_m;
    }
  }
  EXPECT_GT(paved, 500u);
  EXPECT_GT(paint, 100u);
  EXPECT_EQ(sc.objects, 10u);
  EXPECT_EQ(sc.markings, road.markings().size());
  // The road rises 6 % after the vertical curve: the box spans the height gained.
  EXPECT_GT(sc.bbox_max.z() - sc.bbox_min.z(), 10.0);
}

TEST(Scene, IsoLaneChangeHasAllItsCones) {
  const driver::Scenario s = test::shipped_scenario("iso3888-1-double-lane-change.toml");
  const SceneModel sc = build_scene(s, test::shipped_database());
  EXPECT_EQ(sc.objects, s.road.objects().size());
  EXPECT_EQ(sc.objects, 28u);
  SceneOptions none;
  none.objects = false;
  none.hood = false;
  const SceneModel bare = build_scene(s, test::shipped_database(), none);
  EXPECT_EQ(bare.objects, 0u);
  EXPECT_TRUE(bare.hood.vertices.empty());
  EXPECT_LT(bare.world.vertices.size(), sc.world.vertices.size());
}

TEST(Scene, FlatPlaneIsGroundOnly) {
  const driver::Scenario s = test::scenario("");
  const SceneModel sc = build_scene(s, test::shipped_database());
  for (const Vertex& v : sc.world.vertices) ASSERT_EQ(v.pos[2], 0.0f);
  EXPECT_EQ(sc.markings, 0u);
}

TEST(Scene, EnvironmentComesFromTheScenario) {
  const driver::Scenario s =
      test::scenario("[environment]\nfog_visibility_m = 150.0\ntime_of_day = \"night\"\n");
  const Environment e = environment_of(s);
  EXPECT_EQ(e.fog_visibility_m, 150.0);
  EXPECT_TRUE(e.night);
  EXPECT_FALSE(environment_of(test::scenario("")).night);
  EXPECT_EQ(environment_of(test::scenario("")).fog_visibility_m, 0.0);
}

}  // namespace
}  // namespace drivesim::visual

namespace drivesim::visual {
namespace {

TEST(Legend, LettersTheLabelInDotMatrixGlyphs) {
  const VisualDatabase db = test::shipped_database();
  const ModelEntry& sign = db.objects[static_cast<std::size_t>(road::ObjectKind::kSign)];
  ASSERT_GT(sign.legend_width_m, 0);
  // '8' has 17 lit dots and '0' 19 in the 5×7 font: one quad (4 vertices, 2 triangles) each.
  const Mesh m = legend_mesh(sign, "80");
  EXPECT_EQ(m.vertices.size(), 4u * (17 + 19));
  EXPECT_EQ(m.indices.size(), 6u * (17 + 19));
  // Inside the legend box, on the plate's face.
  for (const Vertex& v : m.vertices) {
    EXPECT_NEAR(v.pos[0], sign.legend_centre_m.x(), 1e-6);
    EXPECT_LE(std::abs(v.pos[1] - sign.legend_centre_m.y()), 0.5 * sign.legend_width_m + 1e-6);
    EXPECT_LE(std::abs(v.pos[2] - sign.legend_centre_m.z()), 0.5 * sign.legend_height_m + 1e-6);
  }
  // Read from −x the first character is on the reader's left (+y).
  const Mesh one = legend_mesh(sign, "1 ");
  float ymin = 1e9f;
  for (const Vertex& v : one.vertices) ymin = std::min(ymin, v.pos[1]);
  EXPECT_GT(ymin, sign.legend_centre_m.y() - 0.01);
  EXPECT_EQ(legend_mesh(sign, "stop").vertices.size(), legend_mesh(sign, "STOP").vertices.size());
  EXPECT_TRUE(legend_mesh(sign, "").vertices.empty());
  EXPECT_TRUE(legend_mesh(sign, "~~").vertices.empty());           // unknown characters are blank
  EXPECT_TRUE(legend_mesh(db.objects[0], "80").vertices.empty());  // cones have no legend box
}

TEST(Legend, SignsInTheSceneCarryTheirLabels) {
  const VisualDatabase db = test::shipped_database();
  const char* road = R"(
[road]
[[road.segment]]
kind = "straight"
length_m = 100.0
[[road.object]]
kind = "sign"
s_m = 20.0
offset_m = -4.0
label = "%s"
)";
  auto with = [&](const char* label) {
    char text[512];
    std::snprintf(text, sizeof text, road, label);
    return build_scene(test::scenario(text), db).world.vertices.size();
  };
  EXPECT_EQ(with("80") - with(""), 4u * (17 + 19));
}

}  // namespace
}  // namespace drivesim::visual
