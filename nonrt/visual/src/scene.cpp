#include "drivesim/visual/scene.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace drivesim::visual {

Environment environment_of(const driver::Scenario& s) noexcept {
  Environment e;
  e.fog_visibility_m = s.environment.fog_visibility_m.value_or(0.0);
  e.night = s.environment.time_of_day == driver::Environment::TimeOfDay::kNight;
  return e;
}

namespace {

Vertex vtx(double x, double y, double z, const Eigen::Vector3d& n, const Rgb& c, Material m) {
  Vertex v{};
  v.pos[0] = static_cast<float>(x);
  v.pos[1] = static_cast<float>(y);
  v.pos[2] = static_cast<float>(z);
  for (int i = 0; i < 3; ++i) {
    v.normal[i] = static_cast<float>(n[i]);
    v.colour[i] = c[static_cast<std::size_t>(i)];
  }
  v.material = static_cast<float>(m);
  return v;
}

Eigen::Vector3d surface_normal(const road::RoadPose& p) {
  const Eigen::Vector3d t(std::cos(p.heading_rad), std::sin(p.heading_rad), p.grade);
  const Eigen::Vector3d l(-std::sin(p.heading_rad), std::cos(p.heading_rad), p.cross_slope);
  return t.cross(l).normalized();
}

// A strip between two lateral offsets sampled at the stations `ss`; quads between neighbours.
void strip(Mesh& out, const road::Road& road, const std::vector<double>& ss, double d0, double d1,
           double dz0, double dz1, const Rgb& c, Material m) {
  const auto base = static_cast<std::uint32_t>(out.vertices.size());
  road::RoadHint hint;
  for (double s : ss) {
    const road::RoadPose a = road.pose_at(s, d0, hint);
    const road::RoadPose b = road.pose_at(s, d1, hint);
    const Eigen::Vector3d n = surface_normal(a);
    out.vertices.push_back(vtx(a.x_m, a.y_m, a.z_m + dz0, n, c, m));
    out.vertices.push_back(vtx(b.x_m, b.y_m, b.z_m + dz1, n, c, m));
  }
  for (std::uint32_t i = 0; i + 1 < ss.size(); ++i) {
    const std::uint32_t a = base + 2 * i;
    out.indices.insert(out.indices.end(), {a, a + 2, a + 1, a + 1, a + 2, a + 3});
  }
}

// Stations from s0 to s1 at most `step` apart, finer where the road curves (2 cm chord sag).
std::vector<double> stations(const road::Road& road, double s0, double s1, double step) {
  std::vector<double> ss;
  double s = s0;
  road::RoadHint hint;
  while (s < s1) {
    ss.push_back(s);
    const double k = std::abs(road.pose_at(s, 0, hint).curvature_1pm);
    const double h = k > 1e-9 ? std::min(step, std::sqrt(8 * 0.02 / k)) : step;
    s += std::max(h, 0.05);
  }
  ss.push_back(s1);
  return ss;
}

}  // namespace

SceneModel build_scene(const driver::Scenario& scen, const VisualDatabase& db,
                       const SceneOptions& o) {
  const road::Road& road = scen.road;
  SceneModel sc;
  Mesh& w = sc.world;
  const double drop = db.ground_drop_m;

  // The road: lanes, shoulders and verges from s_lo to s_hi (the reference line goes on straight
  // beyond both ends, and so does the drawn road).
  double s_lo = 0, s_hi = 0;
  if (!road.flat_plane()) {
    s_lo = -200.0;
    s_hi = road.length_m() + 300.0;
    const auto ss = stations(road, s_lo, s_hi, db.road_step_m);
    // Lane counts may change per segment: draw each run of constant half width separately.
    road::RoadHint hint;
    std::size_t i0 = 0;
    while (i0 + 1 < ss.size()) {
      const double hw = road.half_width_at(ss[i0], hint);
      std::size_t i1 = i0 + 1;
      while (i1 + 1 < ss.size() && std::abs(road.half_width_at(ss[i1], hint) - hw) < 1e-9) ++i1;
      const std::vector<double> run(ss.begin() + static_cast<long>(i0),
                                    ss.begin() + static_cast<long>(i1) + 1);
      const double sh = road.shoulder_m();
      const double vg = db.verge_width_m;
      strip(w, road, run, -hw, hw, 0, 0, db.asphalt_colour, Material::kAsphalt);
      strip(w, road, run, -hw - sh, -hw, 0, 0, db.shoulder_colour, Material::kAsphalt);
      strip(w, road, run, hw, hw + sh, 0, 0, db.shoulder_colour, Material::kAsphalt);
      strip(w, road, run, -hw - sh - vg, -hw - sh, -drop, 0, db.ground_colour, Material::kGrass);
      strip(w, road, run, hw + sh, hw + sh + vg, 0, -drop, db.ground_colour, Material::kGrass);
      i0 = i1;
    }
    // Markings: paint strips 1 cm above the surface.
    for (const road::Marking& m : road.markings()) {
      if (m.style == road::MarkingStyle::kNone) continue;
      const double a = std::max(m.s_start_m, s_lo), b = std::min(m.s_end_m, s_hi);
      if (!(b > a)) continue;
      const double hwm = 0.5 * m.width_m;
      auto piece = [&](double p0, double p1) {
        if (p1 - p0 < 1e-3) return;
        strip(w, road, stations(road, p0, p1, db.road_step_m), m.offset_m - hwm, m.offset_m + hwm,
              0.01, 0.01, db.paint_colour, Material::kPaint);
      };
      if (m.style == road::MarkingStyle::kSolid) {
        piece(a, b);
      } else {
        const double period = m.dash_m + m.gap_m;
        const double first = m.s_start_m + std::floor((a - m.s_start_m) / period) * period;
        for (double p = first; p < b; p += period) {
          piece(std::max(p, a), std::min(p + m.dash_m, b));
        }
      }
      ++sc.markings;
    }
  }

  // The road's bounding box (or the origin's neighbourhood for the flat plane).
  Eigen::Vector3d lo(-50, -50, 0), hi(50, 50, 0);
  if (!road.flat_plane()) {
    lo = Eigen::Vector3d::Constant(1e30);
    hi = -lo;
    for (const Vertex& v : w.vertices) {
      for (int i = 0; i < 3; ++i) {
        lo[i] = std::min(lo[i], double{v.pos[i]});
        hi[i] = std::max(hi[i], double{v.pos[i]});
      }
    }
  }
  sc.bbox_min = lo;
  sc.bbox_max = hi;

  // The ground: a grid over the box plus `ground_extent_m`, heights from the road's profile
  // (the verge's foot, held beyond it), and a flat ring out to 25 km beyond the grid.
  {
    const double e = db.ground_extent_m, cell = 25.0, ring = 25000.0;
    auto axis = [&](double a, double b) {
      std::vector<double> v{a - e - ring};
      const int n = std::max(1, static_cast<int>(std::ceil((b - a + 2 * e) / cell)));
      for (int i = 0; i <= n; ++i) v.push_back(a - e + (b - a + 2 * e) * i / n);
      v.push_back(b + e + ring);
      return v;
    };
    const auto xs = axis(lo.x(), hi.x()), ys = axis(lo.y(), hi.y());
    const std::size_t nx = xs.size(), ny = ys.size();
    std::vector<double> z(nx * ny, road.flat_plane() ? 0.0 : lo.z());
    if (!road.flat_plane()) {
      for (std::size_t j = 1; j + 1 < ny; ++j) {
        road::RoadHint hint;
        for (std::size_t i = 1; i + 1 < nx; ++i) {
          const road::Projection pr = road.project(xs[i], ys[j], hint);
          const double edge =
              road.half_width_at(pr.s_m, hint) + road.shoulder_m() + db.verge_width_m;
          z[j * nx + i] = road.height(pr.s_m, std::clamp(pr.offset_m, -edge, edge), hint) - drop -
                          (std::abs(pr.offset_m) < edge ? 0.05 : 0.0);
          // The terrain, beyond one cell from the corridor's edge (so that no ground triangle
          // reaching under the verge is lifted), blended in smoothly over blend_m.
          if (db.terrain.present()) {
            const double beyond = std::max({s_lo - pr.s_m, pr.s_m - s_hi, 0.0});
            const double d = std::hypot(std::max(std::abs(pr.offset_m) - edge, 0.0), beyond) - cell;
            const double b = std::max(db.terrain.blend_m, 1e-6);
            const double u = std::clamp(d / b, 0.0, 1.0);
            z[j * nx + i] += u * u * (3 - 2 * u) * db.terrain.height_at(xs[i], ys[j]);
          }
        }
      }
      for (std::size_t j = 0; j < ny; ++j) {
        const std::size_t jj = std::clamp<std::size_t>(j, 1, ny - 2);
        for (std::size_t i = 0; i < nx; ++i) {
          const std::size_t ii = std::clamp<std::size_t>(i, 1, nx - 2);
          z[j * nx + i] = z[jj * nx + ii];
        }
      }
    }
    const auto base = static_cast<std::uint32_t>(w.vertices.size());
    for (std::size_t j = 0; j < ny; ++j) {
      for (std::size_t i = 0; i < nx; ++i) {
        const std::size_t il = i ? i - 1 : i, ir = i + 1 < nx ? i + 1 : i;
        const std::size_t jl = j ? j - 1 : j, jr = j + 1 < ny ? j + 1 : j;
        const double dzdx = (z[j * nx + ir] - z[j * nx + il]) / std::max(xs[ir] - xs[il], 1e-6);
        const double dzdy = (z[jr * nx + i] - z[jl * nx + i]) / std::max(ys[jr] - ys[jl], 1e-6);
        const Eigen::Vector3d n = Eigen::Vector3d(-dzdx, -dzdy, 1).normalized();
        w.vertices.push_back(
            vtx(xs[i], ys[j], z[j * nx + i], n, db.ground_colour, Material::kGrass));
      }
    }
    for (std::size_t j = 0; j + 1 < ny; ++j) {
      for (std::size_t i = 0; i + 1 < nx; ++i) {
        const auto a = base + static_cast<std::uint32_t>(j * nx + i);
        const auto b = a + static_cast<std::uint32_t>(nx);
        w.indices.insert(w.indices.end(), {a, a + 1, b, b, a + 1, b + 1});
      }
    }
  }

  // Roadside objects (ISO 3888 cones included), scaled from the modelled size.
  if (o.objects) {
    for (const road::Object& obj : road.objects()) {
      const ModelEntry& me = db.objects[static_cast<std::size_t>(obj.kind)];
      const double sxy = obj.radius_m / me.radius_m, sz = obj.height_m / me.height_m;
      const double c = std::cos(obj.heading_rad), s = std::sin(obj.heading_rad);
      Mesh m = me.mesh;
      m.append(legend_mesh(me, obj.label));
      for (Vertex& v : m.vertices) {
        const double x = v.pos[0] * sxy, y = v.pos[1] * sxy, zz = v.pos[2] * sz;
        v.pos[0] = static_cast<float>(obj.x_m + c * x - s * y);
        v.pos[1] = static_cast<float>(obj.y_m + s * x + c * y);
        v.pos[2] = static_cast<float>(obj.z_m + zz);
        Eigen::Vector3d n(v.normal[0] / sxy, v.normal[1] / sxy, v.normal[2] / sz);
        n = Eigen::Vector3d(c * n.x() - s * n.y(), s * n.x() + c * n.y(), n.z()).normalized();
        for (int i = 0; i < 3; ++i) v.normal[i] = static_cast<float>(n[i]);
      }
      w.append(m);
      ++sc.objects;
    }
  }
  if (o.hood) sc.hood = db.hood;
  return sc;
}

}  // namespace drivesim::visual
