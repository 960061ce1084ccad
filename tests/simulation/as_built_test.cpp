// The structure as built: parts moved about their centroids, dropped, boxes added; the
// junctions' truth follows their parts; the same seed gives the same world.
#include "verge/simulation/as_built.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "support/test_support.hpp"
#include "verge/cad/mesh.hpp"
#include "verge/common/error.hpp"
#include "verge/common/units.hpp"

namespace verge::simulation {
namespace {

// A floor (part 0) and a wall standing on it at y = 1 (part 1), apart by 1 mm so that no
// corner is shared.
cad::Model FloorAndWall() {
  cad::TriangleMesh m = cad::MakeBox(Vec3(0, 0, -0.01), Vec3(1, 1, 0));
  cad::Append(&m, cad::MakeBox(Vec3(0, 1.001, -0.01), Vec3(1, 1.011, 1)));
  return cad::Model::FromMesh(m, {}, "floor_and_wall");
}

int PartOf(const cad::Model& model, const cad::Junction& j) {
  EXPECT_EQ(j.parts.size(), 1u);
  return j.parts.empty() ? -1 : j.parts[0];
}

TEST(AsBuilt, AListedPartMovesItsJunctionsAboutItsCentroid) {
  const cad::Model model = FloorAndWall();
  ASSERT_EQ(model.parts().size(), 2u);
  AsBuiltSpec spec;
  PartDeviation d;
  d.part = 1;
  d.shift_m = Vec3(0.0, 0.0, 0.02);
  d.rotation_rad = Vec3(0.0, 0.0, DegToRad(0.5));
  spec.parts = {d};
  const AsBuiltWorld world = MakeAsBuiltWorld(model, spec);
  const Vec3 c = model.parts()[1].centroid;
  for (const cad::Junction& j : model.junctions()) {
    Vec3 p;
    ASSERT_TRUE(world.TruePosition(j.id, &p));
    const Vec3 expected = PartOf(model, j) == 1
                              ? Vec3(c + ExpSO3(d.rotation_rad) * (j.position - c) + d.shift_m)
                              : j.position;
    EXPECT_LT((p - expected).norm(), 1e-12) << j.id;
  }
  // The mesh moved with it: same triangles, the wall's vertices raised by about 2 cm.
  EXPECT_EQ(world.mesh->num_triangles(), model.mesh().num_triangles());
  Vec3 lo, hi;
  world.mesh->BoundingBox(&lo, &hi);
  EXPECT_NEAR(hi.z(), 1.02, 0.01);
}

TEST(AsBuilt, AMissingPartIsNeitherRenderedNorMeasured) {
  const cad::Model model = FloorAndWall();
  AsBuiltSpec spec;
  PartDeviation d;
  d.part = 0;
  d.missing = true;
  spec.parts = {d};
  ExtraBox crate;
  crate.min_m = Vec3(0.2, 0.2, 0.0);
  crate.max_m = Vec3(0.4, 0.4, 0.3);
  spec.extra = {crate};
  const AsBuiltWorld world = MakeAsBuiltWorld(model, spec);
  for (const cad::Junction& j : model.junctions()) {
    Vec3 p;
    EXPECT_EQ(world.TruePosition(j.id, &p), PartOf(model, j) != 0) << j.id;
  }
  // The floor's 12 triangles gone, the crate's 12 added.
  EXPECT_EQ(world.mesh->num_triangles(), model.mesh().num_triangles());
  // The crate occludes what is behind it; above it the view is clear.
  EXPECT_FALSE(world.map->IsVisible(Vec3(0.3, -1.0, 0.15), Vec3(0.3, 0.5, 0.15)));
  EXPECT_TRUE(world.map->IsVisible(Vec3(0.3, -1.0, 0.5), Vec3(0.3, 0.5, 0.5)));
}

TEST(AsBuilt, DrawsAreSeededAndOfTheirSigma) {
  const cad::Model model = FloorAndWall();
  AsBuiltSpec spec;
  spec.part_shift_sigma_m = 0.003;
  spec.part_rotation_sigma_rad = DegToRad(0.2);
  spec.seed = 5;
  const AsBuiltWorld a = MakeAsBuiltWorld(model, spec);
  const AsBuiltWorld b = MakeAsBuiltWorld(model, spec);
  ASSERT_EQ(a.deviations.size(), 2u);
  for (int k = 0; k < 2; ++k) {
    EXPECT_EQ(a.deviations[k].shift_m, b.deviations[k].shift_m);
    EXPECT_EQ(a.deviations[k].rotation_rad, b.deviations[k].rotation_rad);
    // 6 sigma bounds every draw of these 12 numbers (P(exceed) ~ 2e-8).
    EXPECT_LT(a.deviations[k].shift_m.cwiseAbs().maxCoeff(), 6 * 0.003);
    EXPECT_GT(a.deviations[k].shift_m.norm(), 0.0);
  }
  spec.seed = 6;
  const AsBuiltWorld c = MakeAsBuiltWorld(model, spec);
  EXPECT_NE(a.deviations[0].shift_m, c.deviations[0].shift_m);
  // Listing a part leaves the other part's draw as it was.
  PartDeviation d;
  d.part = 1;
  spec.seed = 5;
  spec.parts = {d};
  const AsBuiltWorld listed = MakeAsBuiltWorld(model, spec);
  EXPECT_EQ(listed.deviations[0].shift_m, a.deviations[0].shift_m);
  EXPECT_EQ(listed.deviations[1].shift_m, Vec3::Zero());
}

TEST(AsBuilt, AnUnknownPartIsAnErrorNamingTheModel) {
  const cad::Model model = FloorAndWall();
  AsBuiltSpec spec;
  PartDeviation d;
  d.part = 7;
  spec.parts = {d};
  std::string message;
  try {
    MakeAsBuiltWorld(model, spec);
  } catch (const Error& e) {
    message = e.what();
  }
  EXPECT_THAT(message, testing::HasSubstr("part 7 does not exist"));
  EXPECT_THAT(message, testing::HasSubstr("floor_and_wall has 2 parts"));
}

}  // namespace
}  // namespace verge::simulation
