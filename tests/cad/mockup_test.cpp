// The mockup generator and the committed datasets/mockup/mockup.obj.
#include "verge/cad/mockup.hpp"

#include <fstream>
#include <sstream>

#include "support/test_support.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/error.hpp"

namespace verge::cad {
namespace {

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(Mockup, CommittedFileIsTheGeneratorsOutput) {
  const std::string dir = test::MakeTempDir("cad_mockup");
  const MockupOptions options;
  WriteObj(dir + "/mockup.obj", MakeMockup(options), MockupObjHeader(options));
  EXPECT_EQ(ReadText(dir + "/mockup.obj"), ReadText(test::DatasetPath("mockup/mockup.obj")))
      << "regenerate with: verge mockup --out datasets/mockup/mockup.obj";
}

TEST(Mockup, SizeAndFrame) {
  const Model model = Model::Load(test::DatasetPath("mockup/mockup.obj"));
  // Inner 3 x 4 x 2.5 m plus 10 mm plates outside; origin at the floor's inner centre.
  // assimp reads coordinates as float: 1e-6 m.
  EXPECT_THAT(model.bbox_min(), test::IsNearVector(Vec3(-1.51, -2.01, -0.01), 1e-6));
  EXPECT_THAT(model.bbox_max(), test::IsNearVector(Vec3(1.51, 2.01, 2.51), 1e-6));
  EXPECT_LT(model.mesh().num_triangles(), 5000u);  // the renderer rasterises it often
}

// Regression figures of the default mockup (change them only with the generator).
TEST(Mockup, CountsAreStable) {
  const Model model = Model::Load(test::DatasetPath("mockup/mockup.obj"));
  EXPECT_EQ(model.mesh().num_triangles(), 1516u);
  EXPECT_EQ(model.lines().size(), 1076u);
  EXPECT_EQ(model.junctions().size(), 952u);
}

// A head standing in the middle of the cell sees many junctions on every wall, at 1-4 m.
TEST(Mockup, EveryWallHasVisibleJunctionsFromTheCentre) {
  const Model model = Model::Load(test::DatasetPath("mockup/mockup.obj"));
  CameraIntrinsics camera;  // 640 x 480, f = 800 px (about 44 x 33 deg)
  const Vec3 eye(0.2, -0.3, 1.2);
  // Looking at each wall, a little downwards (at the stiffener feet) and upwards.
  const Vec3 targets[] = {Vec3(1.5, -0.3, 0.4), Vec3(-1.5, -0.3, 0.4), Vec3(0.2, 2.0, 0.4),
                          Vec3(0.2, -2.0, 0.4), Vec3(1.5, -0.3, 2.2),  Vec3(-1.5, -0.3, 2.2),
                          Vec3(0.2, 2.0, 2.2),  Vec3(0.2, -2.0, 2.2)};
  for (const Vec3& target : targets) {
    SCOPED_TRACE(target.transpose());
    const Vec3 z = (target - eye).normalized();
    const Vec3 x = z.cross(Vec3(0, 0, 1)).normalized();
    Pose3 world_T_cam = Pose3::Identity();
    world_T_cam.linear().col(0) = x;
    world_T_cam.linear().col(1) = z.cross(x);
    world_T_cam.linear().col(2) = z;
    world_T_cam.translation() = eye;
    const ViewResult view = model.View(camera, world_T_cam);
    // Measured 5-21 per view with the default mockup; 5 is the floor of what the paper's
    // localisation needs from one direction (it pans between several).
    EXPECT_GE(view.junctions.size(), 5u);
    EXPECT_GE(view.lines_in_image, 10);
    for (const VisibleJunction& v : view.junctions) {
      EXPECT_GT(v.depth_m, 0.8);
      EXPECT_LT(v.depth_m, 4.5);
    }
  }
}

TEST(Mockup, OptionsAreValidated) {
  MockupOptions o;
  o.length_x_m = -1;
  EXPECT_THROW(MakeMockup(o), Error);
  o = MockupOptions();
  o.manhole_width_m = 5;
  EXPECT_THROW(MakeMockup(o), Error);
  o = MockupOptions();
  o.long_wall_stiffener_spacing_m = 0.4;  // other spacings are fine
  EXPECT_GT(MakeMockup(o).num_triangles(), 1516u);
}

}  // namespace
}  // namespace verge::cad
