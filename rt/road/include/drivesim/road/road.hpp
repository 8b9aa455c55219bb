#pragma once
// The road: horizontal geometry, vertical profile, lanes, friction and roadside objects.
//
// Lifecycle (ros2_control style): Road::build() runs at configure time (allocates, validates,
// throws std::invalid_argument; not rt-safe). Every query afterwards is const, noexcept,
// allocation-free and O(1) amortised when the caller keeps a RoadHint between calls (rt-safe).
//
// Frames (ISO 8855): earth-fixed X, Y horizontal, Z up; heading measured from X towards Y.
// Along the road: station s [m] is arc length along the reference line (the centreline) from the
// start pose; lateral offset d [m] is positive to the left of the direction of increasing s.
// Curvature is positive for a left turn. Grades and cross-slopes are fractions (0.10 = 10 %).
//
// Horizontal geometry is a G1 chain (position and heading continuous) of straights, arcs and
// clothoids (curvature linear in s). Clothoid positions are integrated at build time with
// 8-point Gauss–Legendre on a dense table (≤ 0.5 m) and interpolated with cubic Hermite
// polynomials whose tangents are the exact unit tangents: error < 1e-6 m for |k| ≤ 0.2 1/m.
// Beyond either end the reference line continues straight along the end tangent, so every s
// and every (x, y) has an answer. With no segments at all (Road()), the road is a flat infinite
// ground plane: s = X, d = Y, z = 0.

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace drivesim::road {

enum class SegmentKind : std::uint8_t { kStraight = 0, kArc = 1, kClothoid = 2 };
enum class ObjectKind : std::uint8_t { kCone = 0, kPost = 1, kSign = 2, kTree = 3 };
enum class MarkingKind : std::uint8_t { kEdge = 0, kLane = 1, kCentre = 2 };
enum class MarkingStyle : std::uint8_t { kNone = 0, kSolid = 1, kDashed = 2 };
enum class Iso3888Part : std::uint8_t { kNone = 0, kPart1 = 1, kPart2 = 2 };

// ---- specification (configure time) ------------------------------------------------------------

struct StartPose {
  double x_m = 0;          // earth X of the reference line at s = 0 [m]
  double y_m = 0;          // earth Y [m]
  double z_m = 0;          // height of the centreline at s = 0 [m]
  double heading_rad = 0;  // from X towards Y [rad]
};

struct SegmentSpec {
  SegmentKind kind = SegmentKind::kStraight;
  double length_m = 0;             // arc length along the reference line (> 0) [m]
  double curvature_start_1pm = 0;  // arc: the curvature; clothoid: at the start [1/m]
  double curvature_end_1pm = 0;    // clothoid: at the end (ignored for straight and arc) [1/m]
  int lanes = 0;                   // 0 = the road's default
  double lane_width_m = 0;         // 0 = the road's default [m]
  double mu = 0;                   // tyre–road friction coefficient, 0 = the road's default [-]
};

// From station s_m on the grade becomes `grade` (a fraction), reached by a parabolic vertical
// curve (grade linear in s) that starts at s_m and is transition_m long.
struct GradeSpec {
  double s_m = 0;
  double grade = 0;          // [-] rise per metre of station
  double transition_m = 0;   // [m] 0 = a kink
};

// Cross-slope (superelevation) is piecewise linear between these points and held outside them.
struct CrossSlopeSpec {
  double s_m = 0;
  double cross_slope = 0;    // dz/dd [-]: positive = the surface rises towards the left (+d)
};

// A different friction coefficient over a station interval and a lateral band (a wet patch).
struct FrictionPatch {
  double s_start_m = 0;
  double s_end_m = 0;
  double offset_min_m = -1e9;
  double offset_max_m = 1e9;
  double mu = 1.0;
  std::string label;
};

struct ObjectSpec {
  ObjectKind kind = ObjectKind::kCone;
  bool at_station = true;   // true: s_m/offset_m; false: x_m/y_m
  double s_m = 0;
  double offset_m = 0;
  double x_m = 0;
  double y_m = 0;
  double heading_rad = 0;   // relative to the road heading (at_station) or absolute (x/y) [rad]
  double height_m = 0;      // 0 = the kind's default
  double radius_m = 0;      // footprint radius (cone base, post, trunk/crown); 0 = default
  std::string label;        // free text (a sign's legend)
  int count = 1;            // a row of `count` objects …
  double spacing_m = 0;     // … `spacing_m` apart in station (at_station only)
};

struct Iso3888Spec {
  Iso3888Part part = Iso3888Part::kNone;
  double start_m = 100;         // station of the entry of gate A (section 1) [m]
  double vehicle_width_m = 1.8; // w, the test vehicle's width (without mirrors) [m]
  bool to_left = true;          // the lane change goes to the left (+d)
  double offset_m = 0;          // lateral offset of the centre of gate A [m]
  double cone_spacing_m = 5.0;  // largest distance between cones along a boundary [m]
  double cone_base_radius_m = 0.15;
};

struct RoadSpec {
  StartPose start;
  std::vector<SegmentSpec> segments;
  int lanes = 2;                  // default lane count
  double lane_width_m = 3.5;      // default lane width [m]
  double shoulder_m = 1.0;        // paved beyond the outer lane edges, each side [m]
  double mu = 1.0;                // default friction coefficient [-]
  double off_road_mu = 0.6;       // beyond the shoulders (grass, gravel) [-]
  double initial_grade = 0;       // grade before the first GradeSpec [-]
  std::vector<GradeSpec> grades;  // strictly increasing s_m, transitions may not overlap
  double cross_slope = 0;         // used when cross_slopes is empty [-]
  std::vector<CrossSlopeSpec> cross_slopes;  // strictly increasing s_m
  std::vector<FrictionPatch> patches;
  MarkingStyle edge_marking = MarkingStyle::kSolid;
  MarkingStyle lane_marking = MarkingStyle::kDashed;   // between lanes …
  MarkingStyle centre_marking = MarkingStyle::kDashed; // … except on the reference line
  std::vector<ObjectSpec> objects;
  Iso3888Spec iso3888;
  double clothoid_table_step_m = 0.5;  // spacing of the clothoid sample table [m]
};

// ---- resolved data (what visuals and tests read) -------------------------------------------------

struct Segment {
  SegmentKind kind;
  double s0_m;          // station of the start [m]
  double length_m;      // [m]
  double x0_m, y0_m;    // start point [m]
  double heading0_rad;  // start heading [rad]
  double k0_1pm;        // curvature at the start [1/m]
  double dk_1pm2;       // curvature rate dk/ds [1/m²]
  int lanes;
  double lane_width_m;
  double mu;
  std::uint32_t table_first;  // clothoid samples [table_first, table_first + table_count]
  std::uint32_t table_count;  // number of intervals
  double table_step_m;
};

struct Marking {
  double s_start_m, s_end_m;
  double offset_m;        // lateral position of the line's centre [m]
  MarkingKind kind;       // outer edge, between lanes, or on the reference line (centre)
  MarkingStyle style;
  double width_m;         // painted width [m]
  double dash_m, gap_m;   // dashed lines: paint and gap lengths [m]
};

struct Object {
  ObjectKind kind;
  double x_m, y_m, z_m;   // base point in the earth frame [m]
  double heading_rad;     // [rad]
  double s_m, offset_m;   // where it stands relative to the road [m]
  double height_m, radius_m;
  std::string label;
};

// One ISO 3888 gate (a coned section): the track limits are the cones' inner edges.
struct Gate {
  char name;              // 'A', 'B', 'C'
  double s_start_m, s_end_m;
  double right_m, left_m; // lateral offsets of the right and left track limits [m]
  double centre_m() const noexcept { return 0.5 * (left_m + right_m); }
  double width_m() const noexcept { return left_m - right_m; }
};

// ---- queries --------------------------------------------------------------------------------------

// Kept by the caller between queries (one per moving body): makes look-ups O(1) amortised.
struct RoadHint {
  std::int32_t segment = -1;   // < 0: no hint yet (the first query searches)
  double s_m = 0;              // last station found
  std::int32_t vertical = 0;
  std::int32_t cross = 0;
  bool valid() const noexcept { return segment >= 0; }
};

struct RoadPose {
  double x_m, y_m, z_m;     // the point at (s, d) [m]
  double heading_rad;       // of the reference line at s [rad]
  double curvature_1pm;     // of the line of constant offset d through the point [1/m]
  double grade;             // dz per metre travelled along that line [-]
  double cross_slope;       // dz/dd [-]
};

// A point of the road's surface plan alone (what pose_at() gives as x_m, y_m).
struct RoadPoint {
  double x_m, y_m;  // [m]
};

struct Projection {
  double s_m;               // station of the nearest reference-line point [m]
  double offset_m;          // signed lateral distance, positive left [m]
  double heading_rad;       // reference-line heading at s [rad]
  double curvature_1pm;     // reference-line curvature at s [1/m]
  std::int32_t segment;     // -1 before the start, size() past the end
  bool converged;
};

struct SurfacePoint {
  double z_m;               // surface height under (x, y) [m]
  Eigen::Vector3d normal;   // unit, earth frame, z component > 0
  double mu;                // friction coefficient [-]
  double s_m, offset_m;
  bool on_road;             // within the lanes and shoulders
};

class Road {
 public:
  Road();  // the flat infinite ground plane, mu 1
  static Road build(const RoadSpec& spec);  // not rt-safe; throws std::invalid_argument

  bool flat_plane() const noexcept { return flat_; }
  double length_m() const noexcept { return length_; }
  const StartPose& start() const noexcept { return start_; }

  // rt-safe queries. The hint is read and updated.
  RoadPose pose_at(double s_m, double offset_m, RoadHint& hint) const noexcept;
  RoadPose pose_at(double s_m, double offset_m) const noexcept;  // O(log n), no hint
  // The point at (s, d) alone, bit for bit pose_at()'s x_m and y_m, without the vertical profile,
  // cross-slope and curvature (for callers that only need where the point is, as the virtual
  // driver's path points). Moves hint.segment and hint.s_m as pose_at() does.
  RoadPoint point_at(double s_m, double offset_m, RoadHint& hint) const noexcept;
  // Nearest reference-line point, starting on the hint's segment (O(1)); with no hint a global
  // scan first (O(length)). Closed form on straights and arcs (the lap of an arc nearest the
  // hint), safeguarded Newton on clothoids; when the foot point lies beyond the segment the
  // search moves on to the neighbour. A road that overlaps itself (laps) needs the hint.
  Projection project(double x_m, double y_m, RoadHint& hint) const noexcept;
  SurfacePoint surface(double x_m, double y_m, RoadHint& hint) const noexcept;

  double height(double s_m, double offset_m, RoadHint& hint) const noexcept;
  double mu_at(double s_m, double offset_m, RoadHint& hint) const noexcept;
  int lanes_at(double s_m, RoadHint& hint) const noexcept;
  double lane_width_at(double s_m, RoadHint& hint) const noexcept;
  double half_width_at(double s_m, RoadHint& hint) const noexcept;  // lanes · width / 2 [m]
  // Lane 1 is the rightmost lane; lanes are laid out symmetrically about the reference line.
  double lane_centre_offset(double s_m, int lane, RoadHint& hint) const noexcept;
  // The ISO 3888 gate whose section contains s, or nullptr.
  const Gate* gate_at(double s_m) const noexcept;

  // Configure-time data.
  const std::vector<Segment>& segments() const noexcept { return segments_; }
  const std::vector<Marking>& markings() const noexcept { return markings_; }
  const std::vector<Object>& objects() const noexcept { return objects_; }
  const std::vector<Gate>& gates() const noexcept { return gates_; }
  const std::vector<FrictionPatch>& patches() const noexcept { return patches_; }
  double shoulder_m() const noexcept { return shoulder_; }

 private:
  struct Frame {
    double x, y, heading, curvature;
    double c, s;  // unit tangent: cos and sin of heading
  };
  // Per-segment constants precomputed at build time so that the queries need no trig for
  // straights and one sincos for arcs and clothoids.
  struct SegmentConst {
    double c, s;        // cos and sin of heading0_rad
    double half_width;  // lanes · lane width / 2 [m]
  };
  // The nearest reference-line point with its frame (what project() and surface() share).
  struct Foot {
    double s, offset, heading, curvature;
    double c, sn;          // unit tangent at s
    std::int32_t segment;  // locate(s): in [0, size() - 1], 0 when there are no segments
    bool converged;
  };
  struct Sample {
    double x, y, c, s;  // position and unit tangent (cos, sin) of the heading
  };
  struct VPiece {
    double begin;           // first station of the piece [m]
    double ref, z0, g0, gg; // z = z0 + g0·u + gg·u²/2, u = s − ref
  };
  struct CPiece {
    double begin;
    double ref, c0, dc;     // cross slope = c0 + dc·(s − ref)
  };

  std::int32_t locate(double s, std::int32_t hint) const noexcept;
  std::int32_t search(double s) const noexcept;
  Frame eval(std::int32_t seg, double s) const noexcept;
  Frame eval_curve(std::int32_t seg, double s) const noexcept;  // arcs and clothoids
  const Segment* segment_for(double s, RoadHint& hint) const noexcept;
  void vertical(double s, RoadHint& hint, double& z, double& g) const noexcept;
  void cross(double s, RoadHint& hint, double& c, double& dc) const noexcept;
  double global_search(double x, double y) const noexcept;
  Foot foot(double x, double y, const RoadHint& hint) const noexcept;
  Foot search_foot(double x, double y, const RoadHint& hint) const noexcept;
  double half_width_of(std::int32_t seg) const noexcept;
  double mu_on(double s, double d, std::int32_t seg, double half_width) const noexcept;

  bool flat_ = true;
  StartPose start_;
  double length_ = 0;
  double end_x_ = 0, end_y_ = 0, end_heading_ = 0;
  double start_c_ = 1, start_s_ = 0;  // cos and sin of start_.heading_rad
  double end_c_ = 1, end_s_ = 0;      // cos and sin of end_heading_
  std::vector<Segment> segments_;
  std::vector<SegmentConst> consts_;  // parallel to segments_
  std::vector<Sample> table_;
  std::vector<VPiece> vpieces_;
  std::vector<CPiece> cpieces_;
  std::vector<FrictionPatch> patches_;
  std::vector<Marking> markings_;
  std::vector<Object> objects_;
  std::vector<Gate> gates_;
  int lanes_ = 0;
  double lane_width_ = 3.5;
  double shoulder_ = 0;
  double mu_ = 1.0;
  double off_road_mu_ = 1.0;
};

}  // namespace drivesim::road
