// The geometric measurer's lines (geometric_measurer.hpp, step 5): each CAD branch of the
// junction measured as the planes the true cameras see it in, antiparallel branches as one
// line, the rest of the simulation untouched by them.
#include "verge/simulation/geometric_measurer.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "verge/common/error.hpp"
#include "verge/common/units.hpp"

namespace verge::simulation {
namespace {

using localization::FreeSpaceJunctionMap;
using localization::JunctionMeasurement;
using localization::MapJunction;
using localization::MeasureStatus;

// A wall 2 m ahead of the robot (x = 2) with a cross-shaped junction (four branches along
// y and z, and one along -x, towards the head: seen end-on, 2 deg from the line of sight),
// and a corner junction (two branches) 0.5 m to its side.
std::shared_ptr<FreeSpaceJunctionMap> Wall() {
  MapJunction cross;
  cross.id = 0;
  cross.p_in_world = Vec3(2.0, 0.0, 0.6);
  cross.branch_directions = {Vec3::UnitY(), -Vec3::UnitY(), Vec3::UnitZ(), -Vec3::UnitZ(),
                             -Vec3::UnitX()};
  MapJunction corner;
  corner.id = 1;
  corner.p_in_world = Vec3(2.0, 0.5, 0.6);
  corner.branch_directions = {-Vec3::UnitY(), Vec3::UnitZ()};
  return std::make_shared<FreeSpaceJunctionMap>(std::vector<MapJunction>{cross, corner});
}

measurement::HeadCalibration Head() {
  measurement::HeadCalibration c;
  c.robot_T_head = PoseFromXyzRpy(Vec3(0.0, 0.0, 0.6), Vec3::Zero());
  return c;
}

JunctionMeasurement MeasureAt(int id, const GeometricMeasurerOptions& o) {
  const auto map = Wall();
  GeometricMeasurer m(map, Head(), Head(), measurement::HeadSpec::EuroHead(), o);
  m.SetRobotPose(Pose3::Identity());
  return m.Measure(id, map->Find(id)->p_in_world, Head().robot_T_head);
}

// Every line's two planes hold its branch (head frame = world rotated by nothing here) to
// within 4 sigma of the image line's angle; the cross gives two lines (its end-on branch
// is left out), the corner two.
TEST(GeometricMeasurerLines, EachLineLiesInBothCameraPlanesOfItsBranch) {
  for (int id : {0, 1}) {
    GeometricMeasurerOptions o;
    o.seed = 5;
    const JunctionMeasurement m = MeasureAt(id, o);
    ASSERT_EQ(m.status, MeasureStatus::kOk) << m.message;
    ASSERT_EQ(m.lines.size(), 2u) << "junction " << id;
    EXPECT_EQ(m.line_sigma_rad, o.line_angle_sigma_rad);
    const Vec3 along[2] = {Vec3::UnitY(), Vec3::UnitZ()};
    for (size_t k = 0; k < 2; ++k) {
      for (const Vec3& n : m.lines[k].normal_in_head) {
        EXPECT_NEAR(n.norm(), 1.0, 1e-12);
        EXPECT_LT(std::abs(n.dot(along[k])), std::sin(4 * o.line_angle_sigma_rad))
            << "junction " << id << " line " << k;
      }
      // The planes differ: each holds its own camera's centre.
      EXPECT_GT((m.lines[k].normal_in_head[0] - m.lines[k].normal_in_head[1]).norm(), 1e-3);
    }
  }
}

// Without noise the planes hold their branch exactly; a line seen end-on is left out.
TEST(GeometricMeasurerLines, ExactWithoutNoiseAndEndOnLinesLeftOut) {
  GeometricMeasurerOptions o;
  o.line_angle_sigma_rad = 0.0;
  const JunctionMeasurement m = MeasureAt(0, o);
  ASSERT_EQ(m.lines.size(), 2u);
  EXPECT_LT(std::abs(m.lines[0].normal_in_head[0].dot(Vec3::UnitY())), 1e-12);
  EXPECT_LT(std::abs(m.lines[1].normal_in_head[1].dot(Vec3::UnitZ())), 1e-12);
  // Without the view angle limit the end-on branch (2 deg from the line of sight) is a
  // third line.
  o.min_line_view_angle_rad = 0.0;
  EXPECT_EQ(MeasureAt(0, o).lines.size(), 3u);
}

// The lines draw from their own stream: the bearing is the same whatever their noise.
TEST(GeometricMeasurerLines, TheirNoiseLeavesTheRestOfTheSimulationAsItIs) {
  GeometricMeasurerOptions a, b;
  a.seed = b.seed = 9;
  b.line_angle_sigma_rad = 0.1;
  const JunctionMeasurement ma = MeasureAt(1, a), mb = MeasureAt(1, b);
  ASSERT_EQ(ma.status, MeasureStatus::kOk);
  EXPECT_TRUE(ma.bearing.xn == mb.bearing.xn);
  EXPECT_TRUE(ma.bearing.encoders == mb.bearing.encoders);
  EXPECT_FALSE(ma.lines[0].normal_in_head[0] == mb.lines[0].normal_in_head[0]);
}

TEST(GeometricMeasurerLines, OptionsNameTheField) {
  GeometricMeasurerOptions o;
  o.line_angle_sigma_rad = -1;
  EXPECT_THAT([&] { o.Validate(); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("line_angle_sigma_rad")));
  o = GeometricMeasurerOptions{};
  o.min_line_view_angle_rad = 2;
  EXPECT_THAT([&] { o.Validate(); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("min_line_view_angle_rad")));
}

}  // namespace
}  // namespace verge::simulation
