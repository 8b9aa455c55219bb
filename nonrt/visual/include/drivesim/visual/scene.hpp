#pragma once
// The constant scene model, built from a scenario's road and the visual database at configure
// time (not rt-safe): road surface, shoulders and verges following the reference line
// (straights, arcs, clothoids, grade and cross-slope through road.pose_at), lane markings from
// road.markings(), the ground grid under and around it, roadside objects from road.objects()
// (which include the ISO 3888 cones), and the hood in the vehicle frame.

#include "drivesim/driver/scenario.hpp"
#include "drivesim/visual/database.hpp"

namespace drivesim::visual {

struct Environment {
  double fog_visibility_m = 0;  // meteorological visibility (5 % contrast); 0: no fog
  bool night = false;
};

// The scenario's [environment], overridden by the command line when given.
Environment environment_of(const driver::Scenario& s) noexcept;

struct SceneOptions {
  bool objects = true;  // roadside objects (tests switch them off to isolate their contribution)
  bool hood = true;
};

struct SceneModel {
  Mesh world;  // earth frame
  Mesh hood;   // vehicle frame
  std::size_t objects = 0, markings = 0;
  Eigen::Vector3d bbox_min{0, 0, 0}, bbox_max{0, 0, 0};  // of the road [m]
};

SceneModel build_scene(const driver::Scenario& s, const VisualDatabase& db,
                       const SceneOptions& o = {});

}  // namespace drivesim::visual
