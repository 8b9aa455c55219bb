#pragma once
// The visual database: a TOML manifest (config/visual/visual.toml, read through
// config::TableReader: every error names file:line:column and the key) naming the camera
// defaults, the colours and lighting, and an OBJ mesh per roadside object kind and for the car's
// hood (loaded with tinyobjloader, materials from the .mtl). Not rt-safe (configure time).

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "drivesim/visual/camera.hpp"
#include "drivesim/visual/image.hpp"

namespace drivesim::visual {

using Rgb = std::array<float, 3>;  // linear 0 … 1

// Surface shading chosen per vertex (procedural textures in the fragment shader).
enum class Material : std::uint8_t { kPlain = 0, kAsphalt = 1, kGrass = 2, kPaint = 3 };

struct Vertex {
  float pos[3];     // [m]
  float normal[3];  // unit
  float colour[3];  // base colour
  float material;   // Material as a float (a vertex attribute)
};
static_assert(sizeof(Vertex) == 40);

struct Mesh {
  std::vector<Vertex> vertices;
  std::vector<std::uint32_t> indices;  // triangles
  void append(const Mesh& m);
};

struct ModelEntry {
  std::filesystem::path file;
  double height_m = 1;  // the height and footprint radius of the mesh as modelled: an object
  double radius_m = 1;  // is scaled by its height/height_m vertically, radius/radius_m across
  Mesh mesh;
  // Where an object's label is lettered (5×7 dot-matrix glyphs), in the mesh's frame: the box's
  // centre, facing −x (towards traffic along +x), and its size. legend_width_m = 0: no legend.
  Eigen::Vector3d legend_centre_m{0, 0, 0};
  double legend_width_m = 0, legend_height_m = 0;
  Rgb legend_colour{0.05f, 0.05f, 0.05f};
};

struct Lighting {
  Rgb sun_colour{0.75f, 0.72f, 0.66f};
  double sun_elevation_deg = 40, sun_azimuth_deg = 135;  // azimuth from earth X towards Y
  Rgb ambient_day{0.42f, 0.44f, 0.48f};
  Rgb ambient_night{0.035f, 0.04f, 0.05f};
  Rgb sky_zenith_day{0.30f, 0.50f, 0.85f}, sky_horizon_day{0.72f, 0.80f, 0.92f};
  Rgb sky_zenith_night{0.01f, 0.012f, 0.03f}, sky_horizon_night{0.04f, 0.045f, 0.07f};
  Rgb fog_day{0.72f, 0.74f, 0.76f}, fog_night{0.05f, 0.05f, 0.06f};
};

struct Headlights {
  Eigen::Vector3d left_m{2.0, 0.65, 0.1};  // lamp position from the CG, vehicle frame [m]
  double half_angle_deg = 22;              // cone half-angle (full intensity inside 60 % of it)
  double aim_down_deg = 1.5;               // beam axis below the vehicle's x axis [deg]
  double intensity = 2500;  // light at 1 m on the beam axis (×1/d², capped at 1.5) [-]
};

// An image texture ([textures.grass], [textures.asphalt]): an 8-bit sRGB PNG tiled every
// `scale_m` metres of the world's x and y. The shader divides it by its mean colour (`mean`,
// linear RGB), so the material's colour stays the manifest's and the texture adds the detail.
struct TextureEntry {
  std::filesystem::path file;  // empty: none (the procedural pattern is drawn instead)
  double scale_m = 3;          // one tile across [m]
  Image image;
  Rgb mean{0.5f, 0.5f, 0.5f};  // linear RGB
  bool present() const noexcept { return !image.rgb.empty(); }
};

// A terrain heightmap ([terrain]): a CSV grid of heights (row 0 at y_min, column 0 at x_min),
// spread over the extent and scaled by height_m; clamped to its edge values outside the extent.
// It is added to the ground beyond the road's corridor, blended in over blend_m.
struct Terrain {
  std::filesystem::path file;  // empty: no terrain (the ground follows the road's profile)
  double x_min = 0, y_min = 0, x_max = 0, y_max = 0;  // extent [m]
  double height_m = 1;                                // grid value 1 → this many metres
  double blend_m = 50;  // from the corridor's edge (plus one ground cell) to the full terrain [m]
  int nx = 0, ny = 0;
  std::vector<double> h;  // ny rows of nx values
  bool present() const noexcept { return !h.empty(); }
  double height_at(double x, double y) const noexcept;  // bilinear, [m]
};

struct VisualDatabase {
  std::filesystem::path file;
  CameraConfig camera;
  Lighting lighting;
  Headlights headlights;
  Rgb ground_colour{0.30f, 0.42f, 0.19f};
  double ground_texture_m = 3.0;  // size of the grass pattern [m]
  Rgb asphalt_colour{0.25f, 0.25f, 0.26f};
  Rgb shoulder_colour{0.33f, 0.32f, 0.30f};
  Rgb paint_colour{0.92f, 0.92f, 0.88f};
  double road_step_m = 2.0;       // reference-line sampling of the road mesh [m]
  double verge_width_m = 2.0;     // embankment from the paved edge down to the ground [m]
  double ground_drop_m = 0.3;     // the ground's height below the road's edge [m]
  double ground_extent_m = 2000;  // the ground grid beyond the road's bounding box [m]
  TextureEntry grass_texture, asphalt_texture;  // [textures.grass], [textures.asphalt]
  Terrain terrain;                              // [terrain]
  std::array<ModelEntry, 4> objects;            // by road::ObjectKind: cone, post, sign, tree
  Mesh hood;                                    // vehicle frame, metres from the CG; empty: no hood
};

// Throws config::ConfigError (file:line:col: key '…': rule) or std::runtime_error for a mesh.
VisualDatabase load_database(const std::filesystem::path& manifest);
// The shipped manifest: $DRIVESIM_VISUAL, else config/visual/visual.toml in the working directory,
// else the installed one (<datadir>/drivesim/config/visual/visual.toml), else the source tree's.
std::filesystem::path default_database_path();

// The label lettered in 5×7 dot-matrix glyphs (digits, A–Z, '%', '-', '.', space; lower case
// shown as upper case, other characters blank) into the model's legend box. Empty without a box.
Mesh legend_mesh(const ModelEntry& model, const std::string& label);

// A CSV heightmap: numbers separated by commas, one grid row a line, '#' comments; every row the
// same length, at least 2 × 2. Throws std::runtime_error naming the file (and line).
Terrain read_terrain_csv(const std::filesystem::path& file);

// An OBJ file (tinyobjloader; triangulated; colours from the materials' Kd, normals from the
// file or flat per face). Throws std::runtime_error naming the file.
Mesh load_obj(const std::filesystem::path& file);

}  // namespace drivesim::visual
