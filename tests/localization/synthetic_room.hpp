// A synthetic room for the localisation tests: junctions on a grid on the four walls,
// floor and ceiling of a box (the size of the mockup cell), each with four branches along
// its wall, in free space (everything visible). With the nominal Euro-Head.
#pragma once

#include <cstdint>
#include <memory>

#include "verge/common/random.hpp"
#include "verge/common/units.hpp"
#include "verge/localization/junction_map.hpp"
#include "verge/measurement/head_driver.hpp"

namespace verge::localization::test {

// jitter_m > 0: each junction moved within its wall by Uniform(-jitter_m, jitter_m) along
// both wall axes (seeded by jitter_seed), so that no displacement of the robot maps the
// junctions it sees onto other junctions (an aperiodic room).
inline std::shared_ptr<FreeSpaceJunctionMap> MakeRoom(double spacing_m = 0.5,
                                                      Vec3 lo = Vec3(-1.5, -2.0, 0.0),
                                                      Vec3 hi = Vec3(1.5, 2.0, 2.5),
                                                      double jitter_m = 0.0,
                                                      std::uint64_t jitter_seed = 0) {
  Rng rng(jitter_seed);
  std::vector<MapJunction> js;
  int id = 0;
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      const int u = (axis + 1) % 3, v = (axis + 2) % 3;
      for (double a = lo[u] + spacing_m; a < hi[u] - 1e-9; a += spacing_m)
        for (double b = lo[v] + spacing_m; b < hi[v] - 1e-9; b += spacing_m) {
          MapJunction j;
          j.id = id++;
          j.p_in_world[axis] = side == 0 ? lo[axis] : hi[axis];
          j.p_in_world[u] = a;
          j.p_in_world[v] = b;
          if (jitter_m > 0) {
            j.p_in_world[u] += Uniform(rng, -jitter_m, jitter_m);
            j.p_in_world[v] += Uniform(rng, -jitter_m, jitter_m);
          }
          for (int k : {u, v})
            for (double sgn : {-1.0, 1.0}) {
              Vec3 d = Vec3::Zero();
              d[k] = sgn;
              j.branch_directions.push_back(d);
            }
          js.push_back(j);
        }
    }
  return std::make_shared<FreeSpaceJunctionMap>(std::move(js));
}

inline measurement::HeadCalibration NominalHead() {
  measurement::HeadCalibration c;
  c.robot_T_head = PoseFromXyzRpy(Vec3(0.2, 0.0, 0.6), Vec3::Zero());
  return c;
}

// A robot pose inside the room, pitched and rolled a little as a legged robot stands.
inline Pose3 RobotPose(double x, double y, double yaw_deg) {
  return PoseFromXyzRpy(Vec3(x, y, 0.3), Vec3(DegToRad(1.0), DegToRad(-2.0), DegToRad(yaw_deg)));
}

// A corridor 20 m long, periodic along y with a 0.5 m pitch: junctions every 0.5 m on the
// two walls (x = -1.5, +1.5; heights 0.5-2 m) and on the ceiling (z = 2.5), each with its
// four branches in its plane. With `feature`, three more junctions at y = 0.25 on the
// x = +1.5 wall (heights 0.75, 1.25, 1.75 m): the one thing that is not periodic.
inline std::shared_ptr<FreeSpaceJunctionMap> Corridor(bool feature) {
  std::vector<MapJunction> js;
  auto add = [&](const Vec3& p, const Vec3& u, const Vec3& v) {
    MapJunction j;
    j.id = static_cast<int>(js.size());
    j.p_in_world = p;
    j.branch_directions = {u, -u, v, -v};
    js.push_back(j);
  };
  for (int k = -20; k <= 20; ++k) {
    const double y = 0.5 * k;
    for (double x : {-1.5, 1.5})
      for (double z : {0.5, 1.0, 1.5, 2.0}) add(Vec3(x, y, z), Vec3::UnitY(), Vec3::UnitZ());
    for (double x : {-1.0, -0.5, 0.0, 0.5, 1.0}) add(Vec3(x, y, 2.5), Vec3::UnitX(), Vec3::UnitY());
  }
  if (feature)
    for (double z : {0.75, 1.25, 1.75}) add(Vec3(1.5, 0.25, z), Vec3::UnitY(), Vec3::UnitZ());
  return std::make_shared<FreeSpaceJunctionMap>(std::move(js));
}

}  // namespace verge::localization::test
