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

}  // namespace
}  // namespace drivesim::visual
