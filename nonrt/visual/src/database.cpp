#include "drivesim/visual/database.hpp"

#include <tiny_obj_loader.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "drivesim/config/reader.hpp"

#ifndef DRIVESIM_SOURCE_DIR
#define DRIVESIM_SOURCE_DIR "."
#endif
#ifndef DRIVESIM_DATA_DIR
#define DRIVESIM_DATA_DIR "/usr/local/share/drivesim"
#endif

namespace drivesim::visual {

void Mesh::append(const Mesh& m) {
  const auto base = static_cast<std::uint32_t>(vertices.size());
  vertices.insert(vertices.end(), m.vertices.begin(), m.vertices.end());
  for (std::uint32_t i : m.indices) indices.push_back(base + i);
}

Mesh load_obj(const std::filesystem::path& file) {
  tinyobj::ObjReaderConfig cfg;
  cfg.triangulate = true;
  cfg.mtl_search_path = file.parent_path().string();
  tinyobj::ObjReader reader;
  if (!reader.ParseFromFile(file.string(), cfg)) {
    throw std::runtime_error(file.string() + ": " +
                             (reader.Error().empty() ? "cannot read OBJ" : reader.Error()));
  }
  const auto& attrib = reader.GetAttrib();
  const auto& mats = reader.GetMaterials();
  Mesh mesh;
  for (const auto& shape : reader.GetShapes()) {
    const auto& idx = shape.mesh.indices;
    for (std::size_t f = 0; f + 2 < idx.size(); f += 3) {
      const std::size_t face = f / 3;
      const int mat_id = face < shape.mesh.material_ids.size() ? shape.mesh.material_ids[face] : -1;
      Rgb kd{0.7f, 0.7f, 0.7f};
      if (mat_id >= 0 && static_cast<std::size_t>(mat_id) < mats.size()) {
        const auto& m = mats[static_cast<std::size_t>(mat_id)];
        kd = {m.diffuse[0], m.diffuse[1], m.diffuse[2]};
      }
      float p[3][3];
      for (int k = 0; k < 3; ++k) {
        const auto vi = static_cast<std::size_t>(idx[f + static_cast<std::size_t>(k)].vertex_index);
        for (int c = 0; c < 3; ++c) p[k][c] = attrib.vertices[3 * vi + static_cast<std::size_t>(c)];
      }
      // Flat face normal for faces without normals in the file.
      const float e1[3] = {p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]};
      const float e2[3] = {p[2][0] - p[0][0], p[2][1] - p[0][1], p[2][2] - p[0][2]};
      float fn[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                     e1[0] * e2[1] - e1[1] * e2[0]};
      const float len = std::sqrt(fn[0] * fn[0] + fn[1] * fn[1] + fn[2] * fn[2]);
      if (len > 0) {
        for (float& c : fn) c /= len;
      }
      for (int k = 0; k < 3; ++k) {
        const auto& ix = idx[f + static_cast<std::size_t>(k)];
        Vertex v{};
        for (int c = 0; c < 3; ++c) v.pos[c] = p[k][c];
        if (ix.normal_index >= 0) {
          const auto ni = static_cast<std::size_t>(ix.normal_index);
          for (int c = 0; c < 3; ++c)
            v.normal[c] = attrib.normals[3 * ni + static_cast<std::size_t>(c)];
        } else {
          for (int c = 0; c < 3; ++c) v.normal[c] = fn[c];
        }
        for (int c = 0; c < 3; ++c) v.colour[c] = kd[static_cast<std::size_t>(c)];
        v.material = static_cast<float>(Material::kPlain);
        mesh.indices.push_back(static_cast<std::uint32_t>(mesh.vertices.size()));
        mesh.vertices.push_back(v);
      }
    }
  }
  if (mesh.vertices.empty()) throw std::runtime_error(file.string() + ": no triangles");
  return mesh;
}

double Terrain::height_at(double x, double y) const noexcept {
  if (h.empty()) return 0;
  const double u = std::clamp((x - x_min) / (x_max - x_min), 0.0, 1.0) * (nx - 1);
  const double v = std::clamp((y - y_min) / (y_max - y_min), 0.0, 1.0) * (ny - 1);
  const int i = std::min(static_cast<int>(u), nx - 2), j = std::min(static_cast<int>(v), ny - 2);
  const double fu = u - i, fv = v - j;
  auto at = [&](int a, int b) {
    return h[static_cast<std::size_t>(b) * static_cast<std::size_t>(nx) +
             static_cast<std::size_t>(a)];
  };
  const double lo = at(i, j) + (at(i + 1, j) - at(i, j)) * fu;
  const double hi = at(i, j + 1) + (at(i + 1, j + 1) - at(i, j + 1)) * fu;
  return height_m * (lo + (hi - lo) * fv);
}

Terrain read_terrain_csv(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(file.string() + ": cannot open the terrain file");
  Terrain t;
  t.file = file;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (const auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::stringstream ss(line);
    std::string cell;
    int n = 0;
    while (std::getline(ss, cell, ',')) {
      char* end = nullptr;
      const double v = std::strtod(cell.c_str(), &end);
      if (end == cell.c_str() || !std::isfinite(v) ||
          std::string_view(end).find_first_not_of(" \t\r") != std::string_view::npos) {
        throw std::runtime_error(file.string() + ":" + std::to_string(lineno) +
                                 ": not a number: '" + cell + "'");
      }
      t.h.push_back(v);
      ++n;
    }
    if (t.ny > 0 && n != t.nx) {
      throw std::runtime_error(file.string() + ":" + std::to_string(lineno) + ": " +
                               std::to_string(n) + " values, the first row has " +
                               std::to_string(t.nx));
    }
    t.nx = n;
    ++t.ny;
  }
  if (t.nx < 2 || t.ny < 2) {
    throw std::runtime_error(file.string() + ": a terrain grid needs at least 2 × 2 values");
  }
  return t;
}

namespace {

double srgb_to_linear(double c) {
  return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
}

void read_texture(config::TableReader& t, TextureEntry& e) {
  e.file = t.path("file");
  e.scale_m = t.number("scale_m", {0.05, 1000}, "m", e.scale_m);
  t.finish();
  try {
    e.image = read_png(e.file);
  } catch (const std::runtime_error& err) {
    t.fail("file", err.what());
  }
  double sum[3] = {0, 0, 0};
  for (std::size_t i = 0; i < e.image.rgb.size(); ++i)
    sum[i % 3] += srgb_to_linear(e.image.rgb[i] / 255.0);
  const double n = static_cast<double>(e.image.rgb.size() / 3);
  for (std::size_t c = 0; c < 3; ++c) e.mean[c] = static_cast<float>(std::max(sum[c] / n, 1e-3));
}

Rgb colour(config::TableReader& t, std::string_view key, Rgb fallback) {
  if (!t.has(key)) return fallback;
  const auto v = t.numbers(key, {0.0, 1.0}, "linear RGB", 3, 3);
  return {static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2])};
}

Eigen::Vector3d vec3(config::TableReader& t, std::string_view key, const Eigen::Vector3d& fb,
                     config::Range r) {
  if (!t.has(key)) return fb;
  const auto v = t.numbers(key, r, "m", 3, 3);
  return {v[0], v[1], v[2]};
}

// 5×7 glyphs, one byte per row from the top, bit 4 the leftmost column.
struct Glyph {
  char c;
  std::uint8_t rows[7];
};
constexpr Glyph kFont[] = {
    {'0', {0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E}},
    {'1', {0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E}},
    {'2', {0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F}},
    {'3', {0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E}},
    {'4', {0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02}},
    {'5', {0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E}},
    {'6', {0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E}},
    {'7', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08}},
    {'8', {0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E}},
    {'9', {0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C}},
    {'A', {0x0E, 0x11, 0x11, 0x11, 0x1F, 0x11, 0x11}},
    {'B', {0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E}},
    {'C', {0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E}},
    {'D', {0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C}},
    {'E', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F}},
    {'F', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10}},
    {'G', {0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F}},
    {'H', {0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11}},
    {'I', {0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E}},
    {'J', {0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C}},
    {'K', {0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11}},
    {'L', {0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F}},
    {'M', {0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11}},
    {'N', {0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11}},
    {'O', {0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}},
    {'P', {0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10}},
    {'Q', {0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D}},
    {'R', {0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11}},
    {'S', {0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E}},
    {'T', {0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04}},
    {'U', {0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}},
    {'V', {0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04}},
    {'W', {0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A}},
    {'X', {0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11}},
    {'Y', {0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04}},
    {'Z', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F}},
    {'%', {0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03}},
    {'-', {0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00}},
    {'.', {0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C}},
};

const Glyph* glyph(char c) {
  if (c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
  for (const Glyph& g : kFont) {
    if (g.c == c) return &g;
  }
  return nullptr;
}

}  // namespace

Mesh legend_mesh(const ModelEntry& model, const std::string& label) {
  Mesh m;
  if (model.legend_width_m <= 0 || label.empty()) return m;
  const double cols = 6.0 * static_cast<double>(label.size()) - 1.0;
  const double px = std::min(model.legend_width_m / cols, model.legend_height_m / 7.0);
  // Seen from −x (traffic coming along +x), the reader's right is −y.
  const double y_left = model.legend_centre_m.y() + 0.5 * cols * px;
  const double z_top = model.legend_centre_m.z() + 3.5 * px;
  const auto x = static_cast<float>(model.legend_centre_m.x());
  for (std::size_t k = 0; k < label.size(); ++k) {
    const Glyph* g = glyph(label[k]);
    if (!g) continue;
    for (int r = 0; r < 7; ++r) {
      for (int c = 0; c < 5; ++c) {
        if (!(g->rows[r] & (0x10 >> c))) continue;
        const double y0 = y_left - (6.0 * static_cast<double>(k) + c) * px, y1 = y0 - px;
        const double z0 = z_top - r * px, z1 = z0 - px;
        const auto base = static_cast<std::uint32_t>(m.vertices.size());
        for (const auto& [yy, zz] : {std::pair{y0, z0}, {y1, z0}, {y1, z1}, {y0, z1}}) {
          Vertex v{};
          v.pos[0] = x;
          v.pos[1] = static_cast<float>(yy);
          v.pos[2] = static_cast<float>(zz);
          v.normal[0] = -1;
          for (std::size_t i = 0; i < 3; ++i) v.colour[i] = model.legend_colour[i];
          v.material = static_cast<float>(Material::kPlain);
          m.vertices.push_back(v);
        }
        m.indices.insert(m.indices.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
      }
    }
  }
  return m;
}

VisualDatabase load_database(const std::filesystem::path& manifest) {
  const config::Document doc = config::Document::load(manifest);
  config::TableReader root(doc);
  VisualDatabase db;
  db.file = manifest;
  if (auto v = root.optional_table("visual")) {
    (void)v->string("name", "");
    v->finish();
  }
  if (auto c = root.optional_table("camera")) {
    CameraConfig& cam = db.camera;
    cam.fov_h_deg = c->number("fov_h_deg", {1, 170}, "deg", cam.fov_h_deg);
    cam.fov_v_deg = c->number("fov_v_deg", {1, 170}, "deg", cam.fov_v_deg);
    cam.width_px = static_cast<int>(c->integer("width_px", 8, 8192, "px", cam.width_px));
    cam.height_px = static_cast<int>(c->integer("height_px", 8, 8192, "px", cam.height_px));
    cam.channels = static_cast<int>(c->integer("channels", 1, 8, "", cam.channels));
    if (c->has("channel_yaw_deg")) {
      cam.channel_yaw_deg =
          c->numbers("channel_yaw_deg", {-180, 180}, "deg", static_cast<std::size_t>(cam.channels),
                     static_cast<std::size_t>(cam.channels));
    }
    cam.eye_m = vec3(*c, "eye_m", cam.eye_m, {-10, 10});
    cam.msaa_samples =
        static_cast<int>(c->integer("msaa_samples", 0, 16, "samples", cam.msaa_samples));
    cam.near_m = c->number("near_m", {0.01, 10}, "m", cam.near_m);
    cam.far_m = c->number("far_m", {100, 1e6}, "m", cam.far_m);
    c->finish();
  }
  if (auto l = root.optional_table("lighting")) {
    Lighting& L = db.lighting;
    L.sun_colour = colour(*l, "sun_colour", L.sun_colour);
    L.sun_elevation_deg = l->number("sun_elevation_deg", {0, 90}, "deg", L.sun_elevation_deg);
    L.sun_azimuth_deg = l->number("sun_azimuth_deg", {-360, 360}, "deg", L.sun_azimuth_deg);
    L.ambient_day = colour(*l, "ambient_day", L.ambient_day);
    L.ambient_night = colour(*l, "ambient_night", L.ambient_night);
    L.sky_zenith_day = colour(*l, "sky_zenith_day", L.sky_zenith_day);
    L.sky_horizon_day = colour(*l, "sky_horizon_day", L.sky_horizon_day);
    L.sky_zenith_night = colour(*l, "sky_zenith_night", L.sky_zenith_night);
    L.sky_horizon_night = colour(*l, "sky_horizon_night", L.sky_horizon_night);
    L.fog_day = colour(*l, "fog_day", L.fog_day);
    L.fog_night = colour(*l, "fog_night", L.fog_night);
    l->finish();
  }
  if (auto h = root.optional_table("headlights")) {
    Headlights& H = db.headlights;
    H.left_m = vec3(*h, "left_lamp_m", H.left_m, {-10, 10});
    H.half_angle_deg = h->number("half_angle_deg", {1, 80}, "deg", H.half_angle_deg);
    H.aim_down_deg = h->number("aim_down_deg", {-10, 20}, "deg", H.aim_down_deg);
    H.intensity = h->number("intensity", {0, 1e4}, "", H.intensity);
    h->finish();
  }
  if (auto g = root.optional_table("ground")) {
    db.ground_colour = colour(*g, "colour", db.ground_colour);
    db.ground_texture_m = g->number("texture_m", {0.1, 100}, "m", db.ground_texture_m);
    db.ground_drop_m = g->number("drop_m", {0, 5}, "m", db.ground_drop_m);
    db.ground_extent_m = g->number("extent_m", {10, 20000}, "m", db.ground_extent_m);
    g->finish();
  }
  if (auto r = root.optional_table("road")) {
    db.asphalt_colour = colour(*r, "asphalt_colour", db.asphalt_colour);
    db.shoulder_colour = colour(*r, "shoulder_colour", db.shoulder_colour);
    db.paint_colour = colour(*r, "paint_colour", db.paint_colour);
    db.road_step_m = r->number("step_m", {0.1, 20}, "m", db.road_step_m);
    db.verge_width_m = r->number("verge_width_m", {0.1, 20}, "m", db.verge_width_m);
    r->finish();
  }
  if (auto t = root.optional_table("textures")) {
    if (auto g = t->optional_table("grass")) read_texture(*g, db.grass_texture);
    if (auto a = t->optional_table("asphalt")) read_texture(*a, db.asphalt_texture);
    t->finish();
  }
  if (auto t = root.optional_table("terrain")) {
    const auto file = t->path("heightmap");
    const auto ext = t->numbers("extent_m", {-1e6, 1e6}, "m", 4, 4);
    const double height = t->number("height_m", {0, 1000}, "m");
    const double blend = t->number("blend_m", {0, 10000}, "m", db.terrain.blend_m);
    if (!(ext[2] > ext[0] && ext[3] > ext[1])) {
      t->fail("extent_m", "[x_min, y_min, x_max, y_max] needs x_max > x_min and y_max > y_min");
    }
    t->finish();
    try {
      db.terrain = read_terrain_csv(file);
    } catch (const std::runtime_error& err) {
      t->fail("heightmap", err.what());
    }
    db.terrain.x_min = ext[0];
    db.terrain.y_min = ext[1];
    db.terrain.x_max = ext[2];
    db.terrain.y_max = ext[3];
    db.terrain.height_m = height;
    db.terrain.blend_m = blend;
  }
  config::TableReader models = root.table("models");
  const char* kinds[4] = {"cone", "post", "sign", "tree"};
  for (std::size_t k = 0; k < 4; ++k) {
    config::TableReader m = models.table(kinds[k]);
    ModelEntry& e = db.objects[k];
    e.file = m.path("mesh");
    e.height_m = m.number("height_m", {0.01, 100}, "m");
    e.radius_m = m.number("radius_m", {0.001, 50}, "m");
    if (m.has("legend_centre_m")) {
      e.legend_centre_m = vec3(m, "legend_centre_m", e.legend_centre_m, {-100, 100});
      e.legend_width_m = m.number("legend_width_m", {0.01, 100}, "m");
      e.legend_height_m = m.number("legend_height_m", {0.01, 100}, "m");
      e.legend_colour = colour(m, "legend_colour", e.legend_colour);
    }
    m.finish();
    try {
      e.mesh = load_obj(e.file);
    } catch (const std::runtime_error& err) {
      m.fail("mesh", err.what());
    }
  }
  models.finish();
  if (auto h = root.optional_table("hood")) {
    const auto file = h->path("mesh");
    h->finish();
    try {
      db.hood = load_obj(file);
    } catch (const std::runtime_error& err) {
      h->fail("mesh", err.what());
    }
  }
  root.finish();
  db.camera.validate();
  return db;
}

std::filesystem::path default_database_path() {
  if (const char* e = std::getenv("DRIVESIM_VISUAL"); e && *e) return e;
  if (std::filesystem::exists("config/visual/visual.toml")) return "config/visual/visual.toml";
  const std::filesystem::path installed =
      std::filesystem::path(DRIVESIM_DATA_DIR) / "config/visual/visual.toml";
  if (std::filesystem::exists(installed)) return installed;
  return std::filesystem::path(DRIVESIM_SOURCE_DIR) / "config/visual/visual.toml";
}

}  // namespace drivesim::visual
