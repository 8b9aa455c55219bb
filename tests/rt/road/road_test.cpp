#include "drivesim/road/road.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "drivesim/config/reader.hpp"
#include "drivesim/road/road_config.hpp"

namespace fs = std::filesystem;
using namespace drivesim;
using road::Road;
using road::RoadHint;
using road::RoadSpec;
using road::SegmentKind;
using road::SegmentSpec;

namespace {

// ∫0^u cos(a t²) dt and ∫0^u sin(a t²) dt by their power series (Fresnel integrals), in long
// double: an independent high-accuracy reference for a clothoid starting at zero curvature.
void fresnel_series(long double a, long double u, long double& x, long double& y) {
  const long double z = a * u * u;
  long double p = 1.0L, q = z;  // z^(2n)/(2n)!, z^(2n+1)/(2n+1)!
  x = 0;
  y = 0;
  for (int n = 0; n < 60; ++n) {
    const long double sign = (n % 2 == 0) ? 1.0L : -1.0L;
    x += sign * p * u / (4 * n + 1);
    y += sign * q * u / (4 * n + 3);
    p *= z * z / ((2.0L * n + 1) * (2.0L * n + 2));
    q *= z * z / ((2.0L * n + 2) * (2.0L * n + 3));
  }
}

// Composite Simpson in long double of the unit tangent along heading h0 + k0·u + dk·u²/2.
void simpson_reference(long double h0, long double k0, long double dk, long double u, long double& x,
                       long double& y) {
  const int n = 200000;
  const long double h = u / n;
  x = 0;
  y = 0;
  for (int i = 0; i <= n; ++i) {
    const long double t = i * h;
    const long double th = h0 + k0 * t + 0.5L * dk * t * t;
    const long double w = (i == 0 || i == n) ? 1 : (i % 2 ? 4 : 2);
    x += w * std::cos(th);
    y += w * std::sin(th);
  }
  x *= h / 3;
  y *= h / 3;
}

Road one_clothoid(double k0, double k1, double length, road::StartPose start = {}) {
  RoadSpec spec;
  spec.start = start;
  spec.segments.push_back({SegmentKind::kClothoid, length, k0, k1, 0, 0, 0});
  return Road::build(spec);
}

// The [road] of every shipped scenario that has one.
std::vector<std::pair<std::string, Road>> shipped_roads() {
  std::vector<std::pair<std::string, Road>> out;
  for (const auto& e : fs::directory_iterator(fs::path(DRIVESIM_SOURCE_DIR) / "config/scenarios")) {
    if (e.path().extension() != ".toml") continue;
    const config::Document doc = config::Document::load(e.path());
    config::TableReader root(doc);
    if (auto rd = root.optional_table("road")) {
      out.emplace_back(e.path().filename().string(), road::load_road(*rd));
    }
  }
  return out;
}

TEST(RoadClothoid, EndpointOfA200mClothoidMatchesTheFresnelSeries) {
  // A = 100 m: curvature 0 → 1/50 1/m over 200 m (heading change 2 rad).
  const double L = 200, k1 = 1.0 / 50;
  const Road r = one_clothoid(0, k1, L);
  const long double a = 0.5L * k1 / L;
  for (double u : {37.3, 101.7, 163.25, 200.0}) {
    long double xr, yr;
    fresnel_series(a, u, xr, yr);
    const road::RoadPose p = r.pose_at(u, 0);
    const double err = std::hypot(p.x_m - static_cast<double>(xr), p.y_m - static_cast<double>(yr));
    EXPECT_LT(err, 1e-6) << "u = " << u << " m: error " << err << " m";
    EXPECT_NEAR(p.heading_rad, 0.5 * k1 * u * u / L, 1e-12);
    EXPECT_NEAR(p.curvature_1pm, k1 * u / L, 1e-12);
  }
  // The reference itself is right: the series agrees with Simpson to < 1 µm.
  long double xs, ys, xf, yf;
  simpson_reference(0, 0, k1 / L, L, xs, ys);
  fresnel_series(a, L, xf, yf);
  EXPECT_LT(std::hypot(static_cast<double>(xs - xf), static_cast<double>(ys - yf)), 1e-6);
}

TEST(RoadClothoid, GeneralClothoidMatchesAFineQuadratureEverywhere) {
  const double k0 = -0.02, k1 = 0.05, L = 150, h0 = 0.3;
  const Road r = one_clothoid(k0, k1, L, {10, -5, 0, h0});
  double worst = 0;
  for (double u = 0; u <= L; u += 7.31) {
    long double xr, yr;
    simpson_reference(h0, k0, (k1 - k0) / L, u, xr, yr);
    const road::RoadPose p = r.pose_at(u, 0);
    worst = std::max(worst, std::hypot(p.x_m - 10 - static_cast<double>(xr),
                                       p.y_m + 5 - static_cast<double>(yr)));
  }
  EXPECT_LT(worst, 1e-6) << worst;
}

TEST(RoadGeometry, ArcAndStraightEndpointsAreExact) {
  RoadSpec spec;
  spec.segments.push_back({SegmentKind::kStraight, 50, 0, 0, 0, 0, 0});
  spec.segments.push_back({SegmentKind::kArc, 40 * M_PI / 2, 1.0 / 40, 1.0 / 40, 0, 0, 0});
  spec.segments.push_back({SegmentKind::kArc, 25 * M_PI, -1.0 / 25, -1.0 / 25, 0, 0, 0});
  const Road r = Road::build(spec);
  const auto a = r.pose_at(50 + 20 * M_PI, 0);
  EXPECT_NEAR(a.x_m, 90, 1e-9);
  EXPECT_NEAR(a.y_m, 40, 1e-9);
  EXPECT_NEAR(a.heading_rad, M_PI / 2, 1e-12);
  const auto b = r.pose_at(r.length_m(), 0);  // a right half-circle of radius 25 after it
  EXPECT_NEAR(b.x_m, 140, 1e-9);
  EXPECT_NEAR(b.y_m, 40, 1e-9);
  EXPECT_NEAR(b.heading_rad, -M_PI / 2, 1e-12);
  // Beyond the end the road runs on straight.
  const auto c = r.pose_at(r.length_m() + 10, 0);
  EXPECT_NEAR(c.x_m, 140, 1e-9);
  EXPECT_NEAR(c.y_m, 30, 1e-9);
  // A point offset to the left of a left arc lies on a smaller circle.
  EXPECT_NEAR(r.pose_at(60, 2).curvature_1pm, 1.0 / 38, 1e-12);
}

// Position, heading and curvature on either side of every joint.
void expect_continuous(const Road& r, bool curvature, const std::string& what) {
  for (std::size_t i = 1; i < r.segments().size(); ++i) {
    const double s = r.segments()[i].s0_m;
    RoadHint ha, hb;
    ha.segment = static_cast<std::int32_t>(i - 1);
    hb.segment = static_cast<std::int32_t>(i);
    const double eps = 1e-9;
    const auto a = r.pose_at(s - eps, 0, ha);
    const auto b = r.pose_at(s + eps, 0, hb);
    EXPECT_LT(std::hypot(a.x_m - b.x_m, a.y_m - b.y_m), 3 * eps) << what << " joint " << i;
    EXPECT_NEAR(std::remainder(a.heading_rad - b.heading_rad, 2 * M_PI), 0, 1e-8)
        << what << " joint " << i;
    if (curvature) {
      EXPECT_NEAR(a.curvature_1pm, b.curvature_1pm, 1e-8) << what << " joint " << i;
    }
  }
}

TEST(RoadGeometry, CurvatureIsContinuousAtClothoidJoints) {
  // straight → clothoid → arc → clothoid → arc (other way, through a clothoid) → straight
  RoadSpec spec;
  spec.segments = {{SegmentKind::kStraight, 30, 0, 0, 0, 0, 0},
                   {SegmentKind::kClothoid, 25, 0, 0.04, 0, 0, 0},
                   {SegmentKind::kArc, 20, 0.04, 0.04, 0, 0, 0},
                   {SegmentKind::kClothoid, 40, 0.04, -0.02, 0, 0, 0},
                   {SegmentKind::kArc, 30, -0.02, -0.02, 0, 0, 0},
                   {SegmentKind::kClothoid, 20, -0.02, 0, 0, 0, 0},
                   {SegmentKind::kStraight, 30, 0, 0, 0, 0, 0}};
  expect_continuous(Road::build(spec), true, "built");
  // And the shipped city road, which is laid out with clothoid transitions throughout.
  for (const auto& [name, r] : shipped_roads()) {
    expect_continuous(r, name == "city-stop-and-go.toml", name);
  }
  // The check can fail: a straight straight into an arc jumps in curvature.
  RoadSpec jump;
  jump.segments = {{SegmentKind::kStraight, 10, 0, 0, 0, 0, 0},
                   {SegmentKind::kArc, 10, 0.05, 0.05, 0, 0, 0}};
  const Road j = Road::build(jump);
  RoadHint ha, hb;
  hb.segment = 1;
  EXPECT_GT(std::abs(j.pose_at(10 - 1e-7, 0, ha).curvature_1pm - j.pose_at(10 + 1e-7, 0, hb).curvature_1pm),
            0.04);
}

TEST(RoadProjection, RoundTripWithinAMillimetreOnEveryShippedRoad) {
  const auto roads = shipped_roads();
  ASSERT_GE(roads.size(), 6u);  // demo, accel-brake, hill-hold, city, ISO 4138, ISO 3888-1
  for (const auto& [name, r] : roads) {
    for (double d : {-6.0, -1.75, 0.0, 2.3, 7.0}) {
      // The walking caller's hint starts where it is (the circle laps overlap themselves).
      RoadHint pose_hint, hint;
      hint.segment = 0;
      hint.s_m = -20;
      double worst_s = 0, worst_d = 0;
      int n = 0;
      for (double s = -20; s <= r.length_m() + 20; s += 0.37) {
        const auto p = r.pose_at(s, d, pose_hint);
        const double k = std::max(std::abs(r.pose_at(s, 0).curvature_1pm), 1e-9);
        if (std::abs(d) > 0.5 / k) continue;  // inside half the radius only
        const road::Projection q = r.project(p.x_m, p.y_m, hint);
        ASSERT_TRUE(q.converged) << name << " s=" << s << " d=" << d;
        worst_s = std::max(worst_s, std::abs(q.s_m - s));
        worst_d = std::max(worst_d, std::abs(q.offset_m - d));
        ++n;
      }
      EXPECT_GT(n, 10) << name;
      EXPECT_LT(worst_s, 1e-3) << name << " offset " << d;
      EXPECT_LT(worst_d, 1e-3) << name << " offset " << d;
    }
    // With no hint at all (a global search first) the foot point found reproduces the point.
    for (double s = 0; s <= r.length_m(); s += r.length_m() / 37) {
      const auto p = r.pose_at(s, 1.3);
      RoadHint fresh;
      const road::Projection q = r.project(p.x_m, p.y_m, fresh);
      const auto back = r.pose_at(q.s_m, q.offset_m);
      EXPECT_LT(std::hypot(back.x_m - p.x_m, back.y_m - p.y_m), 1e-3) << name << " s=" << s;
    }
  }
}

TEST(RoadPoint, PointAtIsPoseAtsPositionBitForBitOnEveryShippedRoad) {
  // point_at() is the position-only part of pose_at() (the virtual driver's path points): the
  // same bits on straights, arcs, clothoids and beyond both ends, with and without a road, and
  // the hint it leaves serves the next query as pose_at()'s does.
  auto roads = shipped_roads();
  roads.emplace_back("flat plane", Road());
  for (const auto& [name, r] : roads) {
    RoadHint pose_hint, point_hint;
    int n = 0;
    for (double d : {-4.1, 0.0, 1.75}) {
      for (double s = -30; s <= r.length_m() + 30; s += 0.61) {
        const road::RoadPose p = r.pose_at(s, d, pose_hint);
        const road::RoadPoint q = r.point_at(s, d, point_hint);
        ASSERT_EQ(std::bit_cast<std::uint64_t>(q.x_m), std::bit_cast<std::uint64_t>(p.x_m))
            << name << " s=" << s << " d=" << d;
        ASSERT_EQ(std::bit_cast<std::uint64_t>(q.y_m), std::bit_cast<std::uint64_t>(p.y_m))
            << name << " s=" << s << " d=" << d;
        ASSERT_EQ(point_hint.segment, pose_hint.segment) << name << " s=" << s;
        ASSERT_EQ(point_hint.s_m, pose_hint.s_m) << name << " s=" << s;
        ++n;
      }
    }
    EXPECT_GT(n, 100) << name;
  }
}

TEST(RoadProjection, HintlessProjectionFindsTheNearestPiece) {
  // A hairpin: the two legs are 30 m apart; a point near the second leg projects there.
  RoadSpec spec;
  spec.segments = {{SegmentKind::kStraight, 100, 0, 0, 0, 0, 0},
                   {SegmentKind::kArc, 15 * M_PI, 1.0 / 15, 1.0 / 15, 0, 0, 0},
                   {SegmentKind::kStraight, 100, 0, 0, 0, 0, 0}};
  const Road r = Road::build(spec);
  RoadHint h;
  const auto q = r.project(50, 28, h);
  EXPECT_NEAR(q.s_m, 100 + 15 * M_PI + 50, 1e-6);
  EXPECT_NEAR(q.offset_m, 2, 1e-6);
  // Near the arc's centre region but off the arc: still the right foot point.
  const auto q2 = r.project(112, 15, h);
  const auto back = r.pose_at(q2.s_m, q2.offset_m);
  EXPECT_NEAR(back.x_m, 112, 1e-6);
  EXPECT_NEAR(back.y_m, 15, 1e-6);
}

TEST(RoadVertical, HeightsFollowGradeTransitionsAndCrossSlope) {
  RoadSpec spec;
  spec.start.z_m = 2.0;
  spec.segments = {{SegmentKind::kStraight, 400, 0, 0, 0, 0, 0}};
  spec.grades = {{100, 0.10, 20}, {250, -0.04, 0}};
  spec.cross_slopes = {{0, 0.0}, {50, 0.02}};
  const Road r = Road::build(spec);
  RoadHint h;
  // z = 2 flat to 100 m; parabola to 120 m (gg = 0.1/20 per m); then 10 %; kink at 250 m.
  EXPECT_NEAR(r.height(50, 0, h), 2.0, 1e-12);
  EXPECT_NEAR(r.height(110, 0, h), 2.0 + 0.5 * 0.005 * 100, 1e-12);
  EXPECT_NEAR(r.height(120, 0, h), 3.0, 1e-12);
  EXPECT_NEAR(r.height(200, 0, h), 11.0, 1e-12);
  EXPECT_NEAR(r.height(250, 0, h), 16.0, 1e-12);
  EXPECT_NEAR(r.height(300, 0, h), 14.0, 1e-12);
  EXPECT_NEAR(r.pose_at(200, 0).grade, 0.10, 1e-12);
  EXPECT_NEAR(r.pose_at(110, 0).grade, 0.05, 1e-12);
  // Cross-slope: 0 at s = 0 rising to 2 % at 50 m, then held.
  EXPECT_NEAR(r.height(25, 3, h), 2.0 + 3 * 0.01, 1e-12);
  EXPECT_NEAR(r.height(200, -2, h), 11.0 - 2 * 0.02, 1e-12);
  // The surface under a point: height and normal (−grade back, −cross-slope to the right).
  const road::SurfacePoint sp = r.surface(200, 1.5, h);
  EXPECT_NEAR(sp.z_m, 11.0 + 1.5 * 0.02, 1e-9);
  const Eigen::Vector3d n = Eigen::Vector3d(-0.10, -0.02, 1.0).normalized();
  EXPECT_LT((sp.normal - n).norm(), 1e-9) << sp.normal.transpose();
}

TEST(RoadSurface, NormalIsPerpendicularToTheSurfaceOnACurvedBankedHill) {
  RoadSpec spec;
  spec.segments = {{SegmentKind::kClothoid, 60, 0, 0.03, 0, 0, 0},
                   {SegmentKind::kArc, 80, 0.03, 0.03, 0, 0, 0}};
  spec.grades = {{10, 0.06, 40}};
  spec.cross_slopes = {{0, 0.0}, {60, -0.05}};
  const Road r = Road::build(spec);
  RoadHint h;
  for (double s : {20.0, 55.0, 90.0, 130.0}) {
    for (double d : {-4.0, 0.0, 3.0}) {
      const auto p = r.pose_at(s, d, h);
      const double e = 1e-4;
      const double zx = (r.surface(p.x_m + e, p.y_m, h).z_m - r.surface(p.x_m - e, p.y_m, h).z_m) / (2 * e);
      const double zy = (r.surface(p.x_m, p.y_m + e, h).z_m - r.surface(p.x_m, p.y_m - e, h).z_m) / (2 * e);
      const road::SurfacePoint sp = r.surface(p.x_m, p.y_m, h);
      EXPECT_NEAR(sp.z_m, p.z_m, 1e-9);
      const Eigen::Vector3d n = Eigen::Vector3d(-zx, -zy, 1).normalized();
      EXPECT_LT((sp.normal - n).norm(), 1e-6) << "s=" << s << " d=" << d;
    }
  }
}

TEST(RoadSurface, FrictionPatchesLanesAndOffRoad) {
  RoadSpec spec;
  spec.lanes = 2;
  spec.lane_width_m = 3.5;
  spec.shoulder_m = 1.0;
  spec.mu = 1.0;
  spec.off_road_mu = 0.5;
  spec.segments = {{SegmentKind::kStraight, 100, 0, 0, 0, 0, 0},
                   {SegmentKind::kStraight, 100, 0, 0, 3, 3.0, 0.8}};
  spec.patches = {{40, 60, 0, 3.5, 0.3, "wet"}};
  const Road r = Road::build(spec);
  RoadHint h;
  EXPECT_DOUBLE_EQ(r.surface(50, 1, h).mu, 0.3);    // in the wet patch (left lane)
  EXPECT_DOUBLE_EQ(r.surface(50, -1, h).mu, 1.0);   // right lane, dry
  EXPECT_DOUBLE_EQ(r.surface(50, 4.2, h).mu, 1.0);  // shoulder
  EXPECT_DOUBLE_EQ(r.surface(50, 5.0, h).mu, 0.5);  // grass
  EXPECT_FALSE(r.surface(50, 5.0, h).on_road);
  EXPECT_DOUBLE_EQ(r.surface(150, 0, h).mu, 0.8);   // second segment's own mu
  EXPECT_DOUBLE_EQ(r.lane_centre_offset(50, 1, h), -1.75);
  EXPECT_DOUBLE_EQ(r.lane_centre_offset(50, 2, h), 1.75);
  EXPECT_DOUBLE_EQ(r.lane_centre_offset(150, 1, h), -3.0);  // 3 lanes of 3 m
  EXPECT_EQ(r.lanes_at(150, h), 3);
  // Markings: edges solid, lane lines dashed; segment 1 has 2 edges + the centre line, segment 2
  // 2 edges + 2 lane lines at other offsets (none merge across the change).
  int edges = 0, lanes = 0, centres = 0;
  for (const auto& m : r.markings()) {
    if (m.kind == road::MarkingKind::kEdge) {
      ++edges;
      EXPECT_EQ(m.style, road::MarkingStyle::kSolid);
    } else if (m.kind == road::MarkingKind::kCentre) {
      ++centres;
      EXPECT_DOUBLE_EQ(m.offset_m, 0.0);
      EXPECT_DOUBLE_EQ(m.s_end_m, 100.0);
    } else {
      ++lanes;
      EXPECT_EQ(m.style, road::MarkingStyle::kDashed);
    }
  }
  EXPECT_EQ(edges, 4);
  EXPECT_EQ(lanes, 2);
  EXPECT_EQ(centres, 1);
}

TEST(RoadFlat, NoRoadIsAFlatInfiniteGroundPlane) {
  const Road r;
  EXPECT_TRUE(r.flat_plane());
  RoadHint h;
  const auto p = r.pose_at(123.0, -45.0, h);
  EXPECT_DOUBLE_EQ(p.x_m, 123.0);
  EXPECT_DOUBLE_EQ(p.y_m, -45.0);
  EXPECT_DOUBLE_EQ(p.z_m, 0.0);
  const auto q = r.project(-3e4, 7e3, h);
  EXPECT_NEAR(q.s_m, -3e4, 1e-6);
  EXPECT_NEAR(q.offset_m, 7e3, 1e-6);
  const auto sp = r.surface(1e5, -1e5, h);
  EXPECT_EQ(sp.normal, Eigen::Vector3d::UnitZ());
  EXPECT_DOUBLE_EQ(sp.mu, 1.0);
  EXPECT_TRUE(sp.on_road);
}

TEST(RoadSpecErrors, BadSpecsAreRefused) {
  RoadSpec a;
  a.segments = {{SegmentKind::kArc, 10, 2.0, 2.0, 0, 0, 0}};  // radius 0.5 m
  EXPECT_THROW(Road::build(a), std::invalid_argument);
  RoadSpec b;
  b.segments = {{SegmentKind::kStraight, 100, 0, 0, 0, 0, 0}};
  b.grades = {{10, 0.05, 30}, {20, 0.0, 0}};  // starts inside the previous transition
  EXPECT_THROW(Road::build(b), std::invalid_argument);
  RoadSpec c;
  c.segments = {{SegmentKind::kStraight, -1, 0, 0, 0, 0, 0}};
  EXPECT_THROW(Road::build(c), std::invalid_argument);
}

TEST(RoadQueries, DoNotAllocateAndStayOnTheHint) {
  RoadSpec spec;
  spec.segments = {{SegmentKind::kStraight, 30, 0, 0, 0, 0, 0},
                   {SegmentKind::kClothoid, 25, 0, 0.04, 0, 0, 0},
                   {SegmentKind::kArc, 200, 0.04, 0.04, 0, 0, 0}};
  spec.grades = {{10, 0.05, 20}};
  spec.patches = {{40, 60, -2, 2, 0.4, ""}};
  const Road r = Road::build(spec);
  RoadHint h;
  r.project(0, 0, h);  // the first (hint-less) query may search; it does not allocate either
  double sum = 0;
  test::alloc_counting(true);
  const std::uint64_t before = test::alloc_count();
  for (int i = 0; i < 20000; ++i) {
    const double s = i * 0.0125;
    const auto p = r.pose_at(s, 0.7, h);
    const auto q = r.project(p.x_m, p.y_m, h);
    const auto sp = r.surface(p.x_m, p.y_m, h);
    sum += q.s_m + sp.z_m + sp.mu;
  }
  const std::uint64_t allocs = test::alloc_count() - before;
  test::alloc_counting(false);
  EXPECT_EQ(allocs, 0u);
  EXPECT_GT(sum, 0);
  EXPECT_NEAR(h.s_m, 19999 * 0.0125, 1e-6);
}

}  // namespace

namespace {

// The foot point found by project() is the foot point (along-distance zero in the frame at s)
// to rounding, not just within the millimetre of the round trip above: every piece kind, both
// curvature signs, joints, both straight extensions, an arc of several laps, a moving hint.
TEST(RoadProjection, FootPointIsExactToRoundingOnEveryPieceKind) {
  RoadSpec spec;
  spec.start = {10, -5, 0, 0.3};
  spec.segments = {{SegmentKind::kStraight, 30, 0, 0, 0, 0, 0},
                   {SegmentKind::kClothoid, 25, 0, 0.04, 0, 0, 0},
                   {SegmentKind::kArc, 20, 0.04, 0.04, 0, 0, 0},
                   {SegmentKind::kClothoid, 40, 0.04, -0.02, 0, 0, 0},
                   {SegmentKind::kArc, 30, -0.02, -0.02, 0, 0, 0},
                   {SegmentKind::kClothoid, 20, -0.02, 0, 0, 0, 0},
                   {SegmentKind::kStraight, 30, 0, 0, 0, 0, 0},
                   {SegmentKind::kArc, 3.5 * 2 * M_PI * 10, 0.1, 0.1, 0, 0, 0},  // 3.5 laps
                   {SegmentKind::kClothoid, 50, 0.1, -0.1, 0, 0, 0},
                   {SegmentKind::kArc, 100, -0.1, -0.1, 0, 0, 0}};
  const Road r = Road::build(spec);
  std::vector<std::pair<std::string, const Road*>> roads = {{"synthetic", &r}};
  const auto shipped = shipped_roads();
  for (const auto& [name, sr] : shipped) roads.emplace_back(name, &sr);
  for (const auto& [name, rp] : roads) {
    const Road& rd = *rp;
    for (double d : {-4.0, -0.6, 0.0, 1.9}) {
      RoadHint hint;
      hint.segment = 0;
      hint.s_m = -15;
      double worst_along = 0, worst_s = 0, worst_d = 0, worst_h = 0;
      std::vector<double> stations;
      for (double s = -15; s <= rd.length_m() + 15; s += 0.173) stations.push_back(s);
      for (const auto& g : rd.segments()) stations.push_back(g.s0_m);  // exactly on the joints
      std::sort(stations.begin(), stations.end());
      for (double s : stations) {
        if (std::abs(d) * std::abs(rd.pose_at(s, 0).curvature_1pm) > 0.5) continue;
        const auto p = rd.pose_at(s, d);
        const road::Projection q = rd.project(p.x_m, p.y_m, hint);
        ASSERT_TRUE(q.converged) << name << " s=" << s;
        const auto f = rd.pose_at(q.s_m, 0);
        const double dx = p.x_m - f.x_m, dy = p.y_m - f.y_m;
        const double along = dx * std::cos(f.heading_rad) + dy * std::sin(f.heading_rad);
        worst_along = std::max(worst_along, std::abs(along));
        worst_s = std::max(worst_s, std::abs(q.s_m - s));
        worst_d = std::max(worst_d, std::abs(q.offset_m - d));
        worst_h =
            std::max(worst_h, std::abs(std::remainder(q.heading_rad - f.heading_rad, 2 * M_PI)));
        // (The curvature may jump at a joint, e.g. straight → arc.)
        const auto fb = rd.pose_at(q.s_m - 1e-9, 0), fa = rd.pose_at(q.s_m + 1e-9, 0);
        EXPECT_TRUE(std::abs(q.curvature_1pm - f.curvature_1pm) < 1e-9 ||
                    std::abs(q.curvature_1pm - fb.curvature_1pm) < 1e-9 ||
                    std::abs(q.curvature_1pm - fa.curvature_1pm) < 1e-9)
            << name << " s=" << s;
        const auto last = static_cast<std::int32_t>(rd.segments().size()) - 1;
        EXPECT_EQ(hint.segment, std::clamp(q.segment, 0, last)) << name << " s=" << s;
      }
      EXPECT_LT(worst_along, 1e-9) << name << " d=" << d;
      EXPECT_LT(worst_s, 1e-8) << name << " d=" << d;
      EXPECT_LT(worst_d, 1e-9) << name << " d=" << d;
      EXPECT_LT(worst_h, 1e-11) << name << " d=" << d;
    }
  }
  // A non-finite point has no foot point, and says so.
  RoadHint hn;
  hn.segment = 2;
  hn.s_m = 60;
  const road::Projection bad = r.project(std::nan(""), 3.0, hn);
  EXPECT_FALSE(bad.converged);
  EXPECT_TRUE(std::isnan(bad.s_m));
  // The laps: the same point projects to the lap the hint is on.
  const double lap = 2 * M_PI * 10, arc0 = r.segments()[7].s0_m;
  const auto p = r.pose_at(arc0 + 1.3 * lap, 0.5);
  for (int k : {0, 1, 2}) {
    RoadHint h;
    h.segment = 7;
    h.s_m = arc0 + (0.3 + k) * lap + 0.2;
    EXPECT_NEAR(r.project(p.x_m, p.y_m, h).s_m, arc0 + (0.3 + k) * lap, 1e-8) << "lap " << k;
  }
}

// surface() shares the projection's frame: its height and normal agree with pose_at at the
// foot point on curved, banked, graded pieces (the normal from the finite-difference check above).
TEST(RoadSurface, AgreesWithPoseAtOnEveryPieceKind) {
  RoadSpec spec;
  spec.segments = {{SegmentKind::kStraight, 20, 0, 0, 0, 0, 0},
                   {SegmentKind::kClothoid, 60, 0, -0.03, 0, 0, 0},
                   {SegmentKind::kArc, 80, -0.03, -0.03, 0, 0, 0}};
  spec.grades = {{10, 0.06, 40}};
  spec.cross_slopes = {{0, 0.0}, {60, -0.05}};
  const Road r = Road::build(spec);
  RoadHint h, hp;
  for (double s = 1; s < r.length_m(); s += 3.7) {
    for (double d : {-3.0, 0.4, 2.5}) {
      const auto p = r.pose_at(s, d, hp);
      const road::SurfacePoint sp = r.surface(p.x_m, p.y_m, h);
      EXPECT_NEAR(sp.s_m, s, 1e-9);
      EXPECT_NEAR(sp.offset_m, d, 1e-9);
      EXPECT_NEAR(sp.z_m, p.z_m, 1e-9);
      // The normal is perpendicular to the line of constant offset through the point.
      const Eigen::Vector3d t(std::cos(p.heading_rad), std::sin(p.heading_rad), p.grade);
      EXPECT_LT(std::abs(sp.normal.dot(t.normalized())), 1e-9) << "s=" << s << " d=" << d;
      EXPECT_NEAR(sp.normal.norm(), 1.0, 1e-12);
    }
  }
}

}  // namespace
