// The visual database: the shipped manifest loads with its meshes (tinyobjloader); errors name
// file, line and key.

#include "drivesim/visual/database.hpp"

#include <gtest/gtest.h>

#include <fstream>

#include "drivesim/config/reader.hpp"
#include "visual_test_support.hpp"

namespace drivesim::visual {
namespace {

namespace fs = std::filesystem;

TEST(Database, ShippedManifestLoadsEveryMesh) {
  const VisualDatabase db = test::shipped_database();
  EXPECT_EQ(db.camera.fov_h_deg, 42.0);
  EXPECT_EQ(db.camera.fov_v_deg, 32.0);
  for (const ModelEntry& m : db.objects) {
    EXPECT_GT(m.mesh.vertices.size(), 10u) << m.file;
    // Modelled size: the mesh stands on z = 0 and reaches height_m.
    float zmax = 0, zmin = 1e9f;
    for (const Vertex& v : m.mesh.vertices) {
      zmax = std::max(zmax, v.pos[2]);
      zmin = std::min(zmin, v.pos[2]);
    }
    EXPECT_NEAR(zmin, 0.0, 1e-6) << m.file;
    EXPECT_NEAR(zmax, m.height_m, 1e-3) << m.file;
  }
  EXPECT_GT(db.hood.vertices.size(), 10u);
  // Colours come from the .mtl files: the cone is orange somewhere.
  bool orange = false;
  for (const Vertex& v : db.objects[0].mesh.vertices) {
    orange |= v.colour[0] > 0.9f && v.colour[1] < 0.5f;
  }
  EXPECT_TRUE(orange);
}

fs::path write_manifest(const std::string& name, const std::string& text) {
  const fs::path dir = fs::temp_directory_path() / "drivesim_visual_db_test";
  fs::create_directories(dir);
  const fs::path p = dir / name;
  std::ofstream(p) << text;
  return p;
}

std::string models_block() {
  const std::string m = (test::source_dir() / "config/visual/models").string();
  std::string s;
  for (const char* k : {"cone", "post", "sign", "tree"}) {
    s += std::string("[models.") + k + "]\nmesh = \"" + m + "/" + k +
         ".obj\"\nheight_m = 1.0\nradius_m = 0.1\n";
  }
  return s;
}

TEST(Database, BadValueNamesFileLineAndKey) {
  const fs::path p = write_manifest("bad.toml", "[camera]\nfov_h_deg = 200.0\n" + models_block());
  try {
    (void)load_database(p);
    FAIL() << "accepted";
  } catch (const config::ConfigError& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("bad.toml:2:"), std::string::npos) << w;
    EXPECT_NE(w.find("camera.fov_h_deg"), std::string::npos) << w;
  }
}

TEST(Database, UnknownKeyIsRefused) {
  const fs::path p = write_manifest(
      "unknown.toml", "[ground]\ncolour = [0.1, 0.2, 0.3]\nsize = 3\n" + models_block());
  try {
    (void)load_database(p);
    FAIL() << "accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("ground.size"), std::string::npos) << e.what();
  }
}

TEST(Database, MissingMeshNamesTheKeyAndTheFile) {
  std::string text = models_block();
  text.replace(text.find("cone.obj"), 8, "nothere.obj");
  const fs::path p = write_manifest("nomesh.toml", text);
  try {
    (void)load_database(p);
    FAIL() << "accepted";
  } catch (const config::ConfigError& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("models.cone.mesh"), std::string::npos) << w;
    EXPECT_NE(w.find("nothere.obj"), std::string::npos) << w;
  }
}

TEST(Database, MissingModelTableIsRefused) {
  std::string text = models_block();
  text = text.substr(0, text.find("[models.tree]"));
  const fs::path p = write_manifest("notree.toml", text);
  EXPECT_THROW((void)load_database(p), config::ConfigError);
}

// The error names the manifest's file:line, the key and the file that could not be read.
void expect_config_error(const fs::path& manifest, const std::string& where, const std::string& key,
                         const std::string& file) {
  try {
    (void)load_database(manifest);
    FAIL() << "accepted";
  } catch (const config::ConfigError& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find(manifest.filename().string() + ":" + where), std::string::npos) << w;
    EXPECT_NE(w.find(key), std::string::npos) << w;
    EXPECT_NE(w.find(file), std::string::npos) << w;
  }
}

TEST(Database, ShippedManifestLoadsTexturesAndTerrain) {
  const VisualDatabase db = test::shipped_database();
  ASSERT_TRUE(db.grass_texture.present());
  ASSERT_TRUE(db.asphalt_texture.present());
  EXPECT_EQ(db.grass_texture.image.width, 128);
  EXPECT_DOUBLE_EQ(db.grass_texture.scale_m, 4.0);
  EXPECT_GT(db.grass_texture.mean[1], db.grass_texture.mean[2]);  // green
  ASSERT_TRUE(db.terrain.present());
  EXPECT_EQ(db.terrain.nx, 65);
  EXPECT_EQ(db.terrain.ny, 65);
  // Gentle: within ±height_m, and rolling (not flat).
  double lo = 1e9, hi = -1e9;
  for (double x = -2000; x <= 2000; x += 50) {
    for (double y = -2000; y <= 2000; y += 50) {
      lo = std::min(lo, db.terrain.height_at(x, y));
      hi = std::max(hi, db.terrain.height_at(x, y));
    }
  }
  EXPECT_GE(lo, -6.0);
  EXPECT_LE(hi, 6.0);
  EXPECT_GT(hi - lo, 4.0);
}

TEST(Database, MissingTextureNamesTheManifestLineKeyAndPng) {
  const fs::path p = write_manifest(
      "notex.toml", "[textures.grass]\nfile = \"textures/nothere.png\"\n" + models_block());
  expect_config_error(p, "2:", "textures.grass.file", "nothere.png");
}

TEST(Database, UnreadableTextureNamesTheManifestLineKeyAndPng) {
  const fs::path bad = write_manifest("notapng.png", "this is not a PNG file\n");
  const fs::path p =
      write_manifest("badtex.toml", "[textures]\n[textures.asphalt]\nscale_m = 2.0\nfile = \"" +
                                        bad.string() + "\"\n" + models_block());
  expect_config_error(p, "4:", "textures.asphalt.file", "notapng.png");
}

TEST(Database, MissingTerrainNamesTheManifestLineKeyAndFile) {
  const fs::path p = write_manifest("noterrain.toml",
                                    "[terrain]\nextent_m = [-100.0, -100.0, 100.0, 100.0]\n"
                                    "height_m = 5.0\nheightmap = \"terrain/nothere.csv\"\n" +
                                        models_block());
  expect_config_error(p, "4:", "terrain.heightmap", "nothere.csv");
}

TEST(Database, RaggedTerrainGridNamesItsLine) {
  const fs::path csv = write_manifest("ragged.csv", "# heights\n0, 1, 2\n0, 1\n");
  const fs::path p = write_manifest("ragged.toml", "[terrain]\nheightmap = \"" + csv.string() +
                                                       "\"\nextent_m = [0.0, 0.0, 10.0, 10.0]\n"
                                                       "height_m = 1.0\n" +
                                                       models_block());
  expect_config_error(p, "2:", "terrain.heightmap", "ragged.csv:3:");
}

TEST(Database, TerrainIsBilinearOverItsExtent) {
  const fs::path csv = write_manifest("grid.csv", "0, 1\n2, 3\n");
  const Terrain t0 = read_terrain_csv(csv);
  Terrain t = t0;
  t.x_min = 0;
  t.x_max = 10;
  t.y_min = 0;
  t.y_max = 20;
  t.height_m = 2;
  EXPECT_DOUBLE_EQ(t.height_at(0, 0), 0.0);
  EXPECT_DOUBLE_EQ(t.height_at(10, 0), 2.0);    // row 0 at y_min, column 1 at x_max
  EXPECT_DOUBLE_EQ(t.height_at(0, 20), 4.0);    // row 1 at y_max
  EXPECT_DOUBLE_EQ(t.height_at(5, 10), 3.0);    // the centre: mean of 0, 1, 2, 3 → 1.5 × 2
  EXPECT_DOUBLE_EQ(t.height_at(-50, 99), 4.0);  // clamped to the edge outside the extent
}

}  // namespace
}  // namespace drivesim::visual
