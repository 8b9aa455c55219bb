#include "drivesim/road/road.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "drivesim/road/iso3888.hpp"

namespace drivesim::road {

namespace {

constexpr double kLowest = -std::numeric_limits<double>::max();
constexpr double kInf = std::numeric_limits<double>::infinity();

// 8-point Gauss–Legendre nodes and weights on [-1, 1].
constexpr double kGlX[8] = {-0.9602898564975363, -0.7966664774136267, -0.5255324099163290,
                            -0.1834346424956498, 0.1834346424956498,  0.5255324099163290,
                            0.7966664774136267,  0.9602898564975363};
constexpr double kGlW[8] = {0.1012285362903763, 0.2223810344533745, 0.3137066458778873,
                            0.3626837833783620, 0.3626837833783620, 0.3137066458778873,
                            0.2223810344533745, 0.1012285362903763};

[[noreturn]] void bad(const std::string& what) { throw std::invalid_argument("road: " + what); }

bool finite(double v) { return std::isfinite(v); }

// Walks an index over pieces sorted by `begin` so that begin[i] <= s < begin[i+1].
template <class Piece>
std::int32_t walk(const std::vector<Piece>& v, double s, std::int32_t i) noexcept {
  const auto n = static_cast<std::int32_t>(v.size());
  if (i < 0 || i >= n) i = 0;
  while (i > 0 && s < v[i].begin) --i;
  while (i + 1 < n && s >= v[i + 1].begin) ++i;
  return i;
}

double default_height(ObjectKind k) {
  switch (k) {
    case ObjectKind::kCone: return 0.5;
    case ObjectKind::kPost: return 1.0;
    case ObjectKind::kSign: return 2.2;
    case ObjectKind::kTree: return 8.0;
  }
  return 1.0;
}

double default_radius(ObjectKind k) {
  switch (k) {
    case ObjectKind::kCone: return 0.15;
    case ObjectKind::kPost: return 0.05;
    case ObjectKind::kSign: return 0.05;
    case ObjectKind::kTree: return 0.25;
  }
  return 0.1;
}

}  // namespace

Road::Road() = default;

Road Road::build(const RoadSpec& spec) {
  Road r;
  r.flat_ = false;
  const StartPose& st = spec.start;
  if (!finite(st.x_m) || !finite(st.y_m) || !finite(st.z_m) || !finite(st.heading_rad)) {
    bad("start pose must be finite");
  }
  r.start_ = st;
  r.start_c_ = std::cos(st.heading_rad);
  r.start_s_ = std::sin(st.heading_rad);
  if (spec.lanes < 1 || spec.lanes > 16) bad("lanes must be in [1, 16]");
  if (!(spec.lane_width_m >= 0.5 && spec.lane_width_m <= 10)) bad("lane width must be in [0.5, 10] m");
  if (!(spec.shoulder_m >= 0 && spec.shoulder_m <= 100)) bad("shoulder must be in [0, 100] m");
  if (!(spec.mu > 0 && spec.mu <= 2) || !(spec.off_road_mu > 0 && spec.off_road_mu <= 2)) {
    bad("friction coefficients must be in (0, 2]");
  }
  if (!(spec.clothoid_table_step_m >= 0.01 && spec.clothoid_table_step_m <= 5)) {
    bad("clothoid table step must be in [0.01, 5] m");
  }
  r.lanes_ = spec.lanes;
  r.lane_width_ = spec.lane_width_m;
  r.shoulder_ = spec.shoulder_m;
  r.mu_ = spec.mu;
  r.off_road_mu_ = spec.off_road_mu;

  // Horizontal chain.
  double x = st.x_m, y = st.y_m, h = st.heading_rad, s = 0;
  for (std::size_t i = 0; i < spec.segments.size(); ++i) {
    const SegmentSpec& g = spec.segments[i];
    const std::string which = "segment " + std::to_string(i) + ": ";
    if (!finite(g.length_m) || !(g.length_m > 0) || g.length_m > 1e6) {
      bad(which + "length must be in (0, 1e6] m");
    }
    double k0 = 0, k1 = 0;
    if (g.kind == SegmentKind::kArc) {
      k0 = k1 = g.curvature_start_1pm;
    } else if (g.kind == SegmentKind::kClothoid) {
      k0 = g.curvature_start_1pm;
      k1 = g.curvature_end_1pm;
    }
    if (!finite(k0) || !finite(k1) || std::abs(k0) > 1.0 || std::abs(k1) > 1.0) {
      bad(which + "curvature must be within ±1 1/m (radius ≥ 1 m)");
    }
    Segment sg{};
    sg.kind = g.kind;
    sg.s0_m = s;
    sg.length_m = g.length_m;
    sg.x0_m = x;
    sg.y0_m = y;
    sg.heading0_rad = h;
    sg.k0_1pm = k0;
    sg.dk_1pm2 = (k1 - k0) / g.length_m;
    sg.lanes = g.lanes > 0 ? g.lanes : spec.lanes;
    sg.lane_width_m = g.lane_width_m > 0 ? g.lane_width_m : spec.lane_width_m;
    sg.mu = g.mu > 0 ? g.mu : spec.mu;
    if (sg.lanes > 16 || sg.lane_width_m > 10 || sg.mu > 2) bad(which + "lanes/width/mu out of range");
    sg.table_first = 0;
    sg.table_count = 0;
    sg.table_step_m = 0;
    if (g.kind == SegmentKind::kClothoid) {
      const auto n = static_cast<std::uint32_t>(
          std::max(1.0, std::ceil(g.length_m / spec.clothoid_table_step_m - 1e-9)));
      const double step = g.length_m / n;
      sg.table_first = static_cast<std::uint32_t>(r.table_.size());
      sg.table_count = n;
      sg.table_step_m = step;
      auto heading_at = [&](double u) { return h + k0 * u + 0.5 * sg.dk_1pm2 * u * u; };
      double px = x, py = y;
      r.table_.push_back({px, py, std::cos(h), std::sin(h)});
      for (std::uint32_t j = 0; j < n; ++j) {
        const double ua = j * step, mid = ua + 0.5 * step;
        double ix = 0, iy = 0;
        for (int q = 0; q < 8; ++q) {
          const double th = heading_at(mid + 0.5 * step * kGlX[q]);
          ix += kGlW[q] * std::cos(th);
          iy += kGlW[q] * std::sin(th);
        }
        px += 0.5 * step * ix;
        py += 0.5 * step * iy;
        const double th = heading_at((j + 1) * step);
        r.table_.push_back({px, py, std::cos(th), std::sin(th)});
      }
    }
    r.segments_.push_back(sg);
    r.consts_.push_back({std::cos(h), std::sin(h), 0.5 * sg.lanes * sg.lane_width_m});
    // End pose of this segment (length_ first, so eval does not extrapolate).
    r.length_ = s + g.length_m;
    const Frame e = r.eval(static_cast<std::int32_t>(r.segments_.size() - 1), s + g.length_m);
    x = e.x;
    y = e.y;
    h = h + k0 * g.length_m + 0.5 * sg.dk_1pm2 * g.length_m * g.length_m;
    s += g.length_m;
  }
  r.length_ = s;
  r.end_x_ = x;
  r.end_y_ = y;
  r.end_heading_ = h;
  r.end_c_ = std::cos(h);
  r.end_s_ = std::sin(h);

  // Vertical profile.
  r.vpieces_.push_back({kLowest, 0.0, st.z_m, spec.initial_grade, 0.0});
  if (!finite(spec.initial_grade) || std::abs(spec.initial_grade) > 1) bad("grade must be within ±100 %");
  double last_end = 0;
  for (std::size_t i = 0; i < spec.grades.size(); ++i) {
    const GradeSpec& gp = spec.grades[i];
    if (!finite(gp.s_m) || !finite(gp.grade) || !finite(gp.transition_m) || gp.transition_m < 0 ||
        std::abs(gp.grade) > 1) {
      bad("grade " + std::to_string(i) + ": bad values");
    }
    if (gp.s_m < last_end || (i > 0 && gp.s_m <= spec.grades[i - 1].s_m)) {
      bad("grade " + std::to_string(i) +
          ": stations must increase and transitions may not overlap");
    }
    const VPiece& p = r.vpieces_.back();
    const double u = gp.s_m - p.ref;
    const double z = p.z0 + p.g0 * u + 0.5 * p.gg * u * u;
    const double gprev = p.g0 + p.gg * u;
    if (gp.transition_m > 0) {
      const double gg = (gp.grade - gprev) / gp.transition_m;
      r.vpieces_.push_back({gp.s_m, gp.s_m, z, gprev, gg});
      const double T = gp.transition_m;
      const double z1 = z + gprev * T + 0.5 * gg * T * T;
      r.vpieces_.push_back({gp.s_m + T, gp.s_m + T, z1, gp.grade, 0.0});
    } else {
      r.vpieces_.push_back({gp.s_m, gp.s_m, z, gp.grade, 0.0});
    }
    last_end = gp.s_m + gp.transition_m;
  }

  // Cross-slope profile.
  if (!finite(spec.cross_slope) || std::abs(spec.cross_slope) > 0.5) bad("cross-slope must be within ±50 %");
  if (spec.cross_slopes.empty()) {
    r.cpieces_.push_back({kLowest, 0.0, spec.cross_slope, 0.0});
  } else {
    const auto& c = spec.cross_slopes;
    for (std::size_t i = 0; i < c.size(); ++i) {
      if (!finite(c[i].s_m) || !finite(c[i].cross_slope) || std::abs(c[i].cross_slope) > 0.5) {
        bad("cross-slope " + std::to_string(i) + ": bad values");
      }
      if (i > 0 && c[i].s_m <= c[i - 1].s_m) bad("cross-slope stations must increase");
    }
    r.cpieces_.push_back({kLowest, c[0].s_m, c[0].cross_slope, 0.0});
    for (std::size_t i = 0; i + 1 < c.size(); ++i) {
      r.cpieces_.push_back({c[i].s_m, c[i].s_m, c[i].cross_slope,
                            (c[i + 1].cross_slope - c[i].cross_slope) / (c[i + 1].s_m - c[i].s_m)});
    }
    r.cpieces_.push_back({c.back().s_m, c.back().s_m, c.back().cross_slope, 0.0});
  }

  // Friction patches.
  for (std::size_t i = 0; i < spec.patches.size(); ++i) {
    const FrictionPatch& p = spec.patches[i];
    if (!(p.s_end_m > p.s_start_m) || !(p.offset_max_m > p.offset_min_m) || !(p.mu > 0 && p.mu <= 2)) {
      bad("patch " + std::to_string(i) + ": needs s_end > s_start, offset_max > offset_min, mu in (0, 2]");
    }
  }
  if (spec.patches.size() > 256) bad("at most 256 friction patches");
  r.patches_ = spec.patches;

  // Lane markings, merged over segments where nothing changes.
  for (const Segment& sg : r.segments_) {
    const double W = sg.lanes * sg.lane_width_m;
    for (int i = 0; i <= sg.lanes; ++i) {
      const bool edge = i == 0 || i == sg.lanes;
      const bool centre = !edge && 2 * i == sg.lanes;
      const MarkingStyle style = edge ? spec.edge_marking
                                 : centre ? spec.centre_marking
                                          : spec.lane_marking;
      if (style == MarkingStyle::kNone) continue;
      Marking m{sg.s0_m,
                sg.s0_m + sg.length_m,
                centre ? 0.0 : -0.5 * W + i * sg.lane_width_m,
                edge ? MarkingKind::kEdge : centre ? MarkingKind::kCentre : MarkingKind::kLane,
                style,
                edge ? 0.15 : 0.12,
                style == MarkingStyle::kDashed ? 3.0 : 0.0,
                style == MarkingStyle::kDashed ? 9.0 : 0.0};
      bool merged = false;
      for (auto it = r.markings_.rbegin(); it != r.markings_.rend(); ++it) {
        if (it->s_end_m == m.s_start_m && it->offset_m == m.offset_m && it->kind == m.kind &&
            it->style == m.style) {
          it->s_end_m = m.s_end_m;
          merged = true;
          break;
        }
      }
      if (!merged) r.markings_.push_back(m);
    }
  }

  // ISO 3888 gates and their cones, then the listed objects.
  std::vector<ObjectSpec> objs;
  if (spec.iso3888.part != Iso3888Part::kNone) {
    r.gates_ = iso3888_gates(spec.iso3888);
    objs = iso3888_cones(spec.iso3888, r.gates_);
  }
  objs.insert(objs.end(), spec.objects.begin(), spec.objects.end());
  RoadHint hint;
  for (std::size_t i = 0; i < objs.size(); ++i) {
    const ObjectSpec& o = objs[i];
    if (o.count < 1 || o.count > 100000 || (o.count > 1 && !o.at_station)) {
      bad("object " + std::to_string(i) + ": count must be ≥ 1 (rows need a station)");
    }
    if (o.height_m < 0 || o.radius_m < 0) bad("object " + std::to_string(i) + ": negative size");
    for (int k = 0; k < o.count; ++k) {
      Object ob;
      ob.kind = o.kind;
      ob.height_m = o.height_m > 0 ? o.height_m : default_height(o.kind);
      ob.radius_m = o.radius_m > 0 ? o.radius_m : default_radius(o.kind);
      ob.label = o.label;
      if (o.at_station) {
        ob.s_m = o.s_m + k * o.spacing_m;
        ob.offset_m = o.offset_m;
        const RoadPose p = r.pose_at(ob.s_m, ob.offset_m, hint);
        ob.x_m = p.x_m;
        ob.y_m = p.y_m;
        ob.z_m = p.z_m;
        ob.heading_rad = p.heading_rad + o.heading_rad;
      } else {
        ob.x_m = o.x_m;
        ob.y_m = o.y_m;
        RoadHint h2;
        const SurfacePoint sp = r.surface(o.x_m, o.y_m, h2);
        ob.s_m = sp.s_m;
        ob.offset_m = sp.offset_m;
        ob.z_m = sp.z_m;
        ob.heading_rad = o.heading_rad;
      }
      r.objects_.push_back(std::move(ob));
    }
  }
  return r;
}

// ---- rt-safe part ---------------------------------------------------------------------------------

std::int32_t Road::search(double s) const noexcept {
  // Binary search: the last segment starting at or before s.
  std::int32_t lo = 0, hi = static_cast<std::int32_t>(segments_.size()) - 1;
  while (lo < hi) {
    const std::int32_t mid = (lo + hi + 1) / 2;
    if (segments_[mid].s0_m <= s)
      lo = mid;
    else
      hi = mid - 1;
  }
  return lo;
}

// Forced inline (and the profile look-ups below): the hint is nearly always right, a body moves
// centimetres per tick, so the call would cost more than the check.
[[gnu::always_inline]] inline std::int32_t Road::locate(double s,
                                                        std::int32_t hint) const noexcept {
  const auto n = static_cast<std::int32_t>(segments_.size());
  if (n == 0) return 0;
  if (hint < 0 || hint >= n) return search(s);
  std::int32_t i = hint;
  while (i > 0 && s < segments_[i].s0_m) --i;
  while (i + 1 < n && s >= segments_[i + 1].s0_m) ++i;
  return i;
}

// The straight cases inline (no trig: the tangents are precomputed); curves out of line.
[[gnu::always_inline]] inline Road::Frame Road::eval(std::int32_t i, double s) const noexcept {
  const auto n = static_cast<std::int32_t>(segments_.size());
  if (n == 0 || (i == 0 && s < 0)) {
    return {start_.x_m + s * start_c_,
            start_.y_m + s * start_s_,
            start_.heading_rad,
            0.0,
            start_c_,
            start_s_};
  }
  if (i == n - 1 && s > length_) {
    const double u = s - length_;
    return {end_x_ + u * end_c_, end_y_ + u * end_s_, end_heading_, 0.0, end_c_, end_s_};
  }
  const Segment& g = segments_[i];
  if (g.kind == SegmentKind::kStraight) {
    const SegmentConst& k = consts_[i];
    const double u = s - g.s0_m;
    return {g.x0_m + u * k.c, g.y0_m + u * k.s, g.heading0_rad, 0.0, k.c, k.s};
  }
  return eval_curve(i, s);
}

Road::Frame Road::eval_curve(std::int32_t i, double s) const noexcept {
  const Segment& g = segments_[i];
  const SegmentConst& k = consts_[i];
  const double u = s - g.s0_m;
  switch (g.kind) {
    case SegmentKind::kStraight:
      break;
    case SegmentKind::kArc: {
      // Chord of length u·sinc(half) along heading0 + half; the chord direction and the end
      // tangent are the start tangent rotated by half and twice half (one sincos in all).
      const double half = 0.5 * g.k0_1pm * u;
      const double sh = std::sin(half), ch = std::cos(half);
      const double chord = std::abs(half) < 1e-4 ? u * (1.0 - half * half / 6.0) : u * (sh / half);
      const double cm = k.c * ch - k.s * sh, sm = k.s * ch + k.c * sh;
      return {g.x0_m + chord * cm, g.y0_m + chord * sm, g.heading0_rad + 2.0 * half, g.k0_1pm,
              cm * ch - sm * sh,   sm * ch + cm * sh};
    }
    case SegmentKind::kClothoid: {
      const double heading = g.heading0_rad + g.k0_1pm * u + 0.5 * g.dk_1pm2 * u * u;
      const double curv = g.k0_1pm + g.dk_1pm2 * u;
      const double step = g.table_step_m;
      double jf = std::floor(u / step);
      jf = std::clamp(jf, 0.0, static_cast<double>(g.table_count - 1));
      const auto j = static_cast<std::uint32_t>(jf);
      const double t = (u - jf * step) / step;
      const Sample& a = table_[g.table_first + j];
      const Sample& b = table_[g.table_first + j + 1];
      // Cubic Hermite on [0, 1] with tangents step·(cos, sin).
      const double t2 = t * t, t3 = t2 * t;
      const double h00 = 2 * t3 - 3 * t2 + 1, h10 = t3 - 2 * t2 + t;
      const double h01 = -2 * t3 + 3 * t2, h11 = t3 - t2;
      const double x = h00 * a.x + h10 * step * a.c + h01 * b.x + h11 * step * b.c;
      const double y = h00 * a.y + h10 * step * a.s + h01 * b.y + h11 * step * b.s;
      return {x, y, heading, curv, std::cos(heading), std::sin(heading)};
    }
  }
  return {0, 0, 0, 0, 1, 0};
}

const Segment* Road::segment_for(double s, RoadHint& hint) const noexcept {
  if (segments_.empty()) return nullptr;
  hint.segment = locate(s, hint.segment);
  return &segments_[hint.segment];
}

[[gnu::always_inline]] inline void Road::vertical(double s, RoadHint& hint, double& z,
                                                  double& g) const noexcept {
  if (vpieces_.empty()) {
    z = 0;
    g = 0;
    return;
  }
  hint.vertical = walk(vpieces_, s, hint.vertical);
  const VPiece& p = vpieces_[hint.vertical];
  const double u = s - p.ref;
  z = p.z0 + p.g0 * u + 0.5 * p.gg * u * u;
  g = p.g0 + p.gg * u;
}

[[gnu::always_inline]] inline void Road::cross(double s, RoadHint& hint, double& c,
                                               double& dc) const noexcept {
  if (cpieces_.empty()) {
    c = 0;
    dc = 0;
    return;
  }
  hint.cross = walk(cpieces_, s, hint.cross);
  const CPiece& p = cpieces_[hint.cross];
  c = p.c0 + p.dc * (s - p.ref);
  dc = p.dc;
}

RoadPose Road::pose_at(double s, double d, RoadHint& hint) const noexcept {
  hint.segment = locate(s, hint.segment);
  hint.s_m = s;
  const Frame f = eval(hint.segment, s);
  const double c = f.c, sn = f.s;
  double zc, g, cs, dcs;
  vertical(s, hint, zc, g);
  cross(s, hint, cs, dcs);
  const double stretch = 1.0 - f.curvature * d;  // ds along the offset line per ds of station
  RoadPose p;
  p.x_m = f.x - d * sn;
  p.y_m = f.y + d * c;
  p.z_m = zc + d * cs;
  p.heading_rad = f.heading;
  p.curvature_1pm = std::abs(stretch) > 1e-12 ? f.curvature / stretch : 0.0;
  p.grade = std::abs(stretch) > 1e-12 ? (g + d * dcs) / stretch : 0.0;
  p.cross_slope = cs;
  return p;
}

RoadPoint Road::point_at(double s, double d, RoadHint& hint) const noexcept {
  hint.segment = locate(s, hint.segment);
  hint.s_m = s;
  const Frame f = eval(hint.segment, s);
  return {f.x - d * f.s, f.y + d * f.c};  // pose_at()'s arithmetic
}

RoadPose Road::pose_at(double s, double d) const noexcept {
  RoadHint h;
  return pose_at(s, d, h);
}

double Road::global_search(double x, double y) const noexcept {
  // Candidates on the two straight extensions, then a scan of every segment.
  double best_s = 0, best_d2 = kInf;
  auto consider = [&](double s) {
    const Frame f = eval(locate(s, -1), s);
    const double d2 = (f.x - x) * (f.x - x) + (f.y - y) * (f.y - y);
    if (d2 < best_d2) {
      best_d2 = d2;
      best_s = s;
    }
  };
  {
    const double u = (x - start_.x_m) * std::cos(start_.heading_rad) +
                     (y - start_.y_m) * std::sin(start_.heading_rad);
    consider(segments_.empty() ? u : std::min(u, 0.0));
  }
  if (segments_.empty()) return best_s;
  {
    const double u = (x - end_x_) * std::cos(end_heading_) + (y - end_y_) * std::sin(end_heading_);
    consider(length_ + std::max(u, 0.0));
  }
  for (std::size_t i = 0; i < segments_.size(); ++i) {
    const Segment& g = segments_[i];
    const double kmax = std::max(std::abs(g.k0_1pm), std::abs(g.k0_1pm + g.dk_1pm2 * g.length_m));
    const double step = std::min(2.0, kmax > 0 ? 0.2 / kmax : 2.0);
    const int n = static_cast<int>(std::ceil(g.length_m / step));
    for (int k = 0; k <= n; ++k) {
      const double s = g.s0_m + g.length_m * k / n;
      const Frame f = eval(static_cast<std::int32_t>(i), s);
      const double d2 = (f.x - x) * (f.x - x) + (f.y - y) * (f.y - y);
      if (d2 < best_d2) {
        best_d2 = d2;
        best_s = s;
      }
    }
  }
  return best_s;
}

// Most queries: the hint lies on a straight and so does the foot point. This is the straight
// case of search_foot(), kept small so that it inlines and skips the general search's set-up.
inline Road::Foot Road::foot(double x, double y, const RoadHint& hint) const noexcept {
  if (hint.valid() && hint.s_m >= 0 && hint.s_m <= length_ && !segments_.empty()) {
    const std::int32_t i = locate(hint.s_m, hint.segment);
    const Segment& g = segments_[i];
    if (g.kind == SegmentKind::kStraight) {
      const SegmentConst& k = consts_[i];
      const double dx = x - g.x0_m, dy = y - g.y0_m;
      const double fs = g.s0_m + (dx * k.c + dy * k.s);
      // (At the very end the foot belongs to the next segment: the general case sorts that out.)
      if (fs >= g.s0_m && fs < g.s0_m + g.length_m) {
        return {fs, -dx * k.s + dy * k.c, g.heading0_rad, 0.0, k.c, k.s, i, true};
      }
    }
  }
  return search_foot(x, y, hint);
}

Road::Foot Road::search_foot(double x, double y, const RoadHint& hint) const noexcept {
  const auto n = static_cast<std::int32_t>(segments_.size());
  const auto clamped = [n](std::int32_t p) { return std::clamp(p, 0, std::max(n - 1, 0)); };
  if (!std::isfinite(x) || !std::isfinite(y)) {  // no foot point: say so, keep the segment
    constexpr double nan = std::numeric_limits<double>::quiet_NaN();
    return {nan, nan, nan, nan, nan, nan, hint.valid() ? clamped(hint.segment) : 0, false};
  }
  double s = hint.valid() ? hint.s_m : global_search(x, y);
  if (!std::isfinite(s)) s = global_search(x, y);
  // Pieces: -1 the straight before the start (with no segments: the whole line), 0 … n-1 the
  // segments, n the straight beyond the end. Each piece gives its foot point or says on which
  // side of it the foot lies; the search then moves on. Coming back to the piece it just left
  // means the foot is the joint between them (along-distance changes sign there, G1 chain).
  std::int32_t piece = n == 0 || s < 0 ? -1
                       : s > length_   ? n
                                       : locate(s, hint.valid() ? hint.segment : -1);
  std::int32_t from = std::numeric_limits<std::int32_t>::min();
  double ref = s;  // where the search on this piece starts [m]
  // locate(s) for a foot point s on `piece`: only its very end belongs to the next segment.
  const auto seg_of = [&](std::int32_t p, double fs) {
    return p >= 0 && p + 1 < n && fs >= segments_[p + 1].s0_m ? p + 1 : clamped(p);
  };
  for (std::int32_t hop = 0; hop < n + 3; ++hop) {
    int dir = 0;  // -1: the foot lies before this piece, +1: beyond it
    const bool line = piece < 0 || piece >= n || segments_[piece].kind == SegmentKind::kStraight ||
                      (segments_[piece].kind == SegmentKind::kArc && segments_[piece].k0_1pm == 0);
    if (line) {
      // Straight: the foot point is the orthogonal projection, exact in one step.
      double xr, yr, sr, c, sn, heading, lo, hi;
      if (piece < 0) {
        xr = start_.x_m, yr = start_.y_m, sr = 0, c = start_c_, sn = start_s_;
        heading = start_.heading_rad, lo = -kInf, hi = n == 0 ? kInf : 0.0;
      } else if (piece >= n) {
        xr = end_x_, yr = end_y_, sr = length_, c = end_c_, sn = end_s_;
        heading = end_heading_, lo = length_, hi = kInf;
      } else {
        const Segment& g = segments_[piece];
        xr = g.x0_m, yr = g.y0_m, sr = g.s0_m, c = consts_[piece].c, sn = consts_[piece].s;
        heading = g.heading0_rad, lo = g.s0_m, hi = g.s0_m + g.length_m;
      }
      const double dx = x - xr, dy = y - yr;
      const double fs = sr + (dx * c + dy * sn);
      if (fs < lo) {
        dir = -1;
      } else if (fs > hi) {
        dir = 1;
      } else {
        return {fs, -dx * sn + dy * c, heading, 0.0, c, sn, seg_of(piece, fs), true};
      }
    } else if (segments_[piece].kind == SegmentKind::kArc) {
      // Arc: in the start frame the point is (a, l) and the centre (0, 1/k); the foot lies on the
      // ray from the centre, heading0 + atan2(k·a, 1 − k·l) round the circle (both signs of k).
      const Segment& g = segments_[piece];
      const SegmentConst& kc = consts_[piece];
      const double k = g.k0_1pm, L = g.length_m;
      const double dx = x - g.x0_m, dy = y - g.y0_m;
      const double a = dx * kc.c + dy * kc.s, l = -dx * kc.s + dy * kc.c;
      const double q = 1.0 - k * l, ka = k * a;
      double u = std::atan2(ka, q) / k;  // in [-P/2, P/2], P = 2π/|k| the lap length
      const double P = 2.0 * M_PI / std::abs(k);
      if (L >= P) {
        u += std::nearbyint((std::clamp(ref - g.s0_m, 0.0, L) - u) / P) * P;  // the hint's lap
      } else if (u < -0.5 * (P - L)) {
        u += P;  // beyond the end: nearer the end than the start round the circle
      }
      const double rho = std::sqrt(q * q + ka * ka);  // |k| · distance from the centre
      if (u < 0) {
        dir = -1;
      } else if (u > L) {
        dir = 1;
      } else if (rho > 0) {
        // Offset (1 − ρ)/k written without cancellation for small k; tangent ⟂ the ray.
        const double c = (kc.c * q - kc.s * ka) / rho, sn = (kc.s * q + kc.c * ka) / rho;
        return {g.s0_m + u,
                (2.0 * l - k * (l * l + a * a)) / (1.0 + rho),
                g.heading0_rad + k * u,
                k,
                c,
                sn,
                seg_of(piece, g.s0_m + u),
                true};
      } else {
        const Frame f = eval(piece, g.s0_m + u);  // at the centre every point is nearest
        return {g.s0_m + u, 1.0 / k, f.heading, f.curvature, f.c, f.s, seg_of(piece, g.s0_m + u),
                false};
      }
    } else {
      // Clothoid: safeguarded Newton on the along-distance within the segment.
      const Segment& g = segments_[piece];
      const double L = g.length_m;
      double u = std::clamp(ref - g.s0_m, 0.0, L);
      double lo = -kInf, hi = kInf;
      for (int it = 0; it < 60 && dir == 0; ++it) {
        const Frame f = eval(piece, g.s0_m + u);
        const double dx = x - f.x, dy = y - f.y;
        const double along = dx * f.c + dy * f.s;  // > 0: the foot point lies ahead of u
        const double lat = -dx * f.s + dy * f.c;
        if (std::abs(along) < 1e-11) {
          return {g.s0_m + u, lat, f.heading, f.curvature, f.c, f.s, seg_of(piece, g.s0_m + u),
                  true};
        }
        if (along > 0 && u >= L) {
          dir = 1;
          break;
        }
        if (along < 0 && u <= 0) {
          dir = -1;
          break;
        }
        if (along > 0)
          lo = std::max(lo, u);
        else
          hi = std::min(hi, u);
        const double denom = std::max(1.0 - f.curvature * lat, 0.1);
        const double kabs = std::abs(f.curvature);
        // A step is at most half a radian of heading; a bracketed step that leaves it bisects.
        const double max_step = kabs > 1e-9 ? std::min(50.0, 0.5 / kabs) : kInf;
        double next = u + std::clamp(along / denom, -max_step, max_step);
        if (std::isfinite(lo) && std::isfinite(hi) && (next <= lo || next >= hi))
          next = 0.5 * (lo + hi);
        const double unclamped = next;
        next = std::clamp(next, 0.0, L);
        if (std::abs(next - u) < 1e-11) {
          // Held at an end with the foot beyond it: not converged, the neighbour has it.
          if (unclamped > L) dir = 1;
          if (unclamped < 0) dir = -1;
          if (dir != 0) break;
          const Frame e = eval(piece, g.s0_m + next);
          return {g.s0_m + next, -(x - e.x) * e.s + (y - e.y) * e.c, e.heading, e.curvature, e.c,
                  e.s,           seg_of(piece, g.s0_m + next),       true};
        }
        u = next;
      }
      if (dir == 0) {  // no convergence in 60 steps: report where it stopped
        const Frame e = eval(piece, g.s0_m + u);
        return {g.s0_m + u, -(x - e.x) * e.s + (y - e.y) * e.c, e.heading, e.curvature, e.c,
                e.s,        seg_of(piece, g.s0_m + u),          false};
      }
    }
    const std::int32_t next = piece + dir;
    // The joint between this piece and the next (station of the later one's start).
    const double joint = dir > 0      ? (piece + 1 >= n ? length_ : segments_[piece + 1].s0_m)
                         : piece >= n ? length_
                         : piece <= 0 ? 0.0
                                      : segments_[piece].s0_m;
    if (next == from) {
      const std::int32_t seg = clamped(dir > 0 ? next : piece);
      const Frame e = eval(seg, joint);
      return {joint, -(x - e.x) * e.s + (y - e.y) * e.c, e.heading, e.curvature, e.c, e.s, seg,
              true};
    }
    from = piece;
    piece = next;
    ref = joint;
  }
  const std::int32_t seg = locate(ref, clamped(piece));
  const Frame e = eval(seg, ref);
  return {ref, -(x - e.x) * e.s + (y - e.y) * e.c, e.heading, e.curvature, e.c, e.s, seg, false};
}

Projection Road::project(double x, double y, RoadHint& hint) const noexcept {
  const Foot f = foot(x, y, hint);
  const std::int32_t seg = f.segment;
  Projection p;
  p.s_m = f.s;
  p.offset_m = f.offset;
  p.heading_rad = f.heading;
  p.curvature_1pm = f.curvature;
  p.converged = f.converged;
  const auto n = static_cast<std::int32_t>(segments_.size());
  p.segment = f.s < 0 ? -1 : (f.s > length_ || n == 0 ? n : seg);
  hint.segment = seg;
  hint.s_m = f.s;
  return p;
}

double Road::height(double s, double d, RoadHint& hint) const noexcept {
  double zc, g, cs, dcs;
  vertical(s, hint, zc, g);
  cross(s, hint, cs, dcs);
  return zc + d * cs;
}

int Road::lanes_at(double s, RoadHint& hint) const noexcept {
  const Segment* g = segment_for(s, hint);
  return g ? g->lanes : lanes_;
}

double Road::lane_width_at(double s, RoadHint& hint) const noexcept {
  const Segment* g = segment_for(s, hint);
  return g ? g->lane_width_m : lane_width_;
}

double Road::half_width_at(double s, RoadHint& hint) const noexcept {
  if (flat_) return kInf;
  const Segment* g = segment_for(s, hint);
  return g ? consts_[hint.segment].half_width : 0.5 * lanes_ * lane_width_;
}

double Road::half_width_of(std::int32_t seg) const noexcept {
  if (flat_) return kInf;
  return segments_.empty() ? 0.5 * lanes_ * lane_width_ : consts_[seg].half_width;
}

// mu_at for a known segment and half width (what surface() already has from the projection).
double Road::mu_on(double s, double d, std::int32_t seg, double half_width) const noexcept {
  if (std::abs(d) > half_width + shoulder_) return off_road_mu_;
  for (const FrictionPatch& p : patches_) {
    if (s >= p.s_start_m && s <= p.s_end_m && d >= p.offset_min_m && d <= p.offset_max_m)
      return p.mu;
  }
  return segments_.empty() ? mu_ : segments_[seg].mu;
}

double Road::lane_centre_offset(double s, int lane, RoadHint& hint) const noexcept {
  if (flat_) return 0;
  const Segment* g = segment_for(s, hint);
  const int n = g ? g->lanes : lanes_;
  const double w = g ? g->lane_width_m : lane_width_;
  return -0.5 * n * w + (std::clamp(lane, 1, n) - 0.5) * w;
}

double Road::mu_at(double s, double d, RoadHint& hint) const noexcept {
  if (flat_) return mu_;
  const double half = half_width_at(s, hint);  // also moves hint.segment to s
  return mu_on(s, d, segments_.empty() ? 0 : hint.segment, half);
}

SurfacePoint Road::surface(double x, double y, RoadHint& hint) const noexcept {
  SurfacePoint sp;
  if (flat_) {
    sp.z_m = 0;
    sp.normal = Eigen::Vector3d::UnitZ();
    sp.mu = mu_;
    sp.s_m = x;
    sp.offset_m = y;
    sp.on_road = true;
    return sp;
  }
  // The projection's frame carries the tangent, so no trig here; its segment serves the
  // half width and friction look-ups.
  const Foot f = foot(x, y, hint);
  const std::int32_t seg = f.segment;
  hint.segment = seg;
  hint.s_m = f.s;
  const double s = f.s, d = f.offset;
  double zc, g, cs, dcs;
  vertical(s, hint, zc, g);
  cross(s, hint, cs, dcs);
  // Surface r(s, d) = (c(s) + d·n(s), zc(s) + d·cs(s)); normal = r_s × r_d, normalised.
  const double c = f.c, sn = f.sn;
  const double a = 1.0 - f.curvature * d;
  const double gz = g + d * dcs;
  Eigen::Vector3d n(a * sn * cs - gz * c, -gz * sn - a * c * cs, a);
  if (a < 0) n = -n;
  const double len = n.norm();
  sp.normal = len > 0 ? Eigen::Vector3d(n / len) : Eigen::Vector3d::UnitZ();
  sp.z_m = zc + d * cs;
  sp.s_m = s;
  sp.offset_m = d;
  const double half = half_width_of(seg);
  sp.on_road = std::abs(d) <= half + shoulder_;
  sp.mu = mu_on(s, d, seg, half);
  return sp;
}

const Gate* Road::gate_at(double s) const noexcept {
  for (const Gate& g : gates_) {
    if (s >= g.s_start_m && s <= g.s_end_m) return &g;
  }
  return nullptr;
}

}  // namespace drivesim::road
