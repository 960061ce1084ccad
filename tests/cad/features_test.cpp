// Feature lines and junctions from meshes with known answers.
#include <algorithm>

#include "support/test_support.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/error.hpp"

namespace verge::cad {
namespace {

// A junction within `tol` of p, or nullptr.
const Junction* JunctionNear(const Model& model, const Vec3& p, double tol = 1e-6) {
  for (const Junction& j : model.junctions()) {
    if ((j.position - p).norm() <= tol) return &j;
  }
  return nullptr;
}

TEST(Features, BoxHasTwelveLinesAndEightCorners) {
  const Model model = Model::FromMesh(MakeBox(Vec3(0, 0, 0), Vec3(1, 2, 3)));
  ASSERT_EQ(model.lines().size(), 12u);
  ASSERT_EQ(model.junctions().size(), 8u);
  for (const FeatureLine& l : model.lines()) {
    // Each edge of the box is 1, 2 or 3 long and has a junction at both ends.
    const double len = l.length();
    EXPECT_TRUE(std::abs(len - 1) < 1e-12 || std::abs(len - 2) < 1e-12 || std::abs(len - 3) < 1e-12)
        << len;
    EXPECT_EQ(l.junction_ids.size(), 2u);
  }
  for (const Junction& j : model.junctions()) {
    EXPECT_EQ(j.line_ids.size(), 3u);
    ASSERT_EQ(j.branch_directions.size(), 3u);
    // The three branches of a box corner are mutually orthogonal and point into the box.
    const Vec3 centre(0.5, 1, 1.5);
    for (size_t a = 0; a < 3; ++a) {
      EXPECT_GT(j.branch_directions[a].dot(centre - j.position), 0);
      for (size_t b = a + 1; b < 3; ++b) {
        EXPECT_NEAR(j.branch_directions[a].dot(j.branch_directions[b]), 0, 1e-12);
      }
    }
  }
}

// A box whose faces are split into a 4x4 grid of quads: the diagonals and the grid edges
// are coplanar, not features; collinear edges merge into the 12 box edges.
TEST(Features, CoplanarTriangulationIsNotAFeature) {
  TriangleMesh m;
  const int n = 4;
  auto face = [&](const Vec3& o, const Vec3& u, const Vec3& v) {
    const int base = static_cast<int>(m.vertices.size());
    for (int i = 0; i <= n; ++i)
      for (int j = 0; j <= n; ++j) m.vertices.push_back(o + u * i / n + v * j / n);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        const int a = base + i * (n + 1) + j, b = a + (n + 1), c = b + 1, d = a + 1;
        m.triangles.push_back({a, b, c});
        m.triangles.push_back({a, c, d});
      }
  };
  const Vec3 X(1, 0, 0), Y(0, 1, 0), Z(0, 0, 1), O(0, 0, 0);
  face(O, Y, X);  // z = 0, normal -z
  face(Z, X, Y);  // z = 1, normal +z
  face(O, X, Z);  // y = 0, normal -y
  face(Y, Z, X);  // y = 1, normal +y
  face(O, Z, Y);  // x = 0, normal -x
  face(X, Y, Z);  // x = 1, normal +x
  const Model model = Model::FromMesh(m);
  EXPECT_EQ(model.lines().size(), 12u);
  EXPECT_EQ(model.junctions().size(), 8u);
  for (const FeatureLine& l : model.lines()) EXPECT_NEAR(l.length(), 1.0, 1e-12);
}

// Two unit boxes sharing a face form a 2 x 1 x 1 box: the shared faces are an internal
// interface (they cancel), the flush side faces are coplanar, so no line at x = 1.
TEST(Features, TouchingPartsShareNoFalseLines) {
  TriangleMesh m = MakeBox(Vec3(0, 0, 0), Vec3(1, 1, 1));
  Append(&m, MakeBox(Vec3(1, 0, 0), Vec3(2, 1, 1)));
  const Model model = Model::FromMesh(m);
  EXPECT_EQ(model.lines().size(), 12u);
  EXPECT_EQ(model.junctions().size(), 8u);
  EXPECT_EQ(JunctionNear(model, Vec3(1, 0, 0)), nullptr);
}

// The foot of a stiffener: a floor plate meets a wall plate (separate parts: the floor's
// top edge lies on the wall face), and a flat bar stands on the floor against the wall.
// Its corner at the wall lies on the interior of the floor-wall crease without sharing
// a vertex: a T junction (the crease passes through, two branches; the bar's edges end).
TEST(Features, StiffenerFootIsATJunction) {
  TriangleMesh m = MakeBox(Vec3(0, 0, -0.01), Vec3(1, 1, 0));   // floor
  Append(&m, MakeBox(Vec3(0, 1, -0.01), Vec3(1, 1.01, 1)));     // wall y = 1
  Append(&m, MakeBox(Vec3(0.495, 0.9, 0), Vec3(0.505, 1, 1)));  // flat bar
  const Model model = Model::FromMesh(m);
  for (double x : {0.495, 0.505}) {
    SCOPED_TRACE(x);
    const Junction* j = JunctionNear(model, Vec3(x, 1, 0), 1e-6);
    ASSERT_NE(j, nullptr);
    // Lines: the crease along x (through), the bar's vertical edge at the wall and its
    // bottom edge along y (both end here).
    EXPECT_EQ(j->line_ids.size(), 3u);
    EXPECT_EQ(j->branch_directions.size(), 4u);
    int along_x = 0;
    for (const Vec3& d : j->branch_directions) along_x += std::abs(d.x()) > 0.999;
    EXPECT_EQ(along_x, 2);
  }
  // The far corners of the bar (off the wall) are corners of the bar only.
  const Junction* c = JunctionNear(model, Vec3(0.495, 0.9, 0), 1e-6);
  ASSERT_NE(c, nullptr);
  EXPECT_EQ(c->line_ids.size(), 3u);
}

// Parts: the connected pieces of the mesh, with their area-weighted centroids; a junction
// belongs to the parts with a vertex at it. The floor and the wall share the corners of
// their common edge, so they are one piece (a weldment); the bar only touches them. Its
// foot corner lies on the floor but is the bar's vertex: the bar's alone.
TEST(Features, PartsAreTheMeshPiecesAndJunctionsKnowTheirs) {
  TriangleMesh m = MakeBox(Vec3(0, 0, -0.01), Vec3(1, 1, 0));   // floor
  Append(&m, MakeBox(Vec3(0, 1, -0.01), Vec3(1, 1.01, 1)));     // wall y = 1, on its edge
  Append(&m, MakeBox(Vec3(0.495, 0.9, 0), Vec3(0.505, 1, 1)));  // flat bar
  Append(&m, MakeBox(Vec3(2, 0, 0), Vec3(2.2, 0.1, 0.3)));      // a box apart
  const Model model = Model::FromMesh(m);
  ASSERT_EQ(model.parts().size(), 3u);
  ASSERT_EQ(model.triangle_parts().size(), model.mesh().num_triangles());
  // A box's surface centroid is its centre.
  EXPECT_LT((model.parts()[1].centroid - Vec3(0.5, 0.95, 0.5)).norm(), 1e-12);
  EXPECT_LT((model.parts()[2].centroid - Vec3(2.1, 0.05, 0.15)).norm(), 1e-12);
  EXPECT_EQ(model.parts()[0].triangles, 24);
  EXPECT_EQ(model.parts()[1].triangles, 12);
  const Junction* foot = JunctionNear(model, Vec3(0.495, 0.9, 0), 1e-6);
  ASSERT_NE(foot, nullptr);
  EXPECT_EQ(foot->parts, std::vector<int>({1}));
  const Junction* corner = JunctionNear(model, Vec3(0, 1, 0), 1e-6);
  ASSERT_NE(corner, nullptr);
  EXPECT_EQ(corner->parts, std::vector<int>({0}));
  const Junction* apart = JunctionNear(model, Vec3(2.2, 0.1, 0.3), 1e-6);
  ASSERT_NE(apart, nullptr);
  EXPECT_EQ(apart->parts, std::vector<int>({2}));
  for (const Junction& j : model.junctions()) EXPECT_FALSE(j.parts.empty()) << j.id;
}

// Two bars crossing in their interiors (an X): bar A along x on top of the plate, bar B
// along y on top of bar A. The crossing of bar A's top edges with bar B's bottom edges are
// interior-interior junctions.
TEST(Features, InteriorCrossingIsAJunction) {
  TriangleMesh m = MakeBox(Vec3(0, 0.45, 0), Vec3(1, 0.55, 0.1));  // bar A along x
  Append(&m, MakeBox(Vec3(0.45, 0, 0.1), Vec3(0.55, 1, 0.2)));     // bar B along y
  const Model model = Model::FromMesh(m);
  // Bar A's top edge y = 0.45 (along x) crosses bar B's bottom edge x = 0.45 (along y).
  const Junction* j = JunctionNear(model, Vec3(0.45, 0.45, 0.1), 1e-6);
  ASSERT_NE(j, nullptr);
  EXPECT_EQ(j->line_ids.size(), 2u);
  EXPECT_EQ(j->branch_directions.size(), 4u);
}

TEST(Features, EmptyAndOneTriangleModels) {
  const Model empty = Model::FromMesh(TriangleMesh{});
  EXPECT_TRUE(empty.lines().empty());
  EXPECT_TRUE(empty.junctions().empty());
  EXPECT_LT(empty.RayCast(Vec3(0, 0, 0), Vec3(1, 0, 0)), 0);
  EXPECT_TRUE(empty.IsVisible(Vec3(0, 0, 0), Vec3(1, 0, 0)));
  EXPECT_TRUE(empty.NearestJunctions(Vec3(0, 0, 0), 3).empty());
  EXPECT_TRUE(empty.JunctionsWithin(Vec3(0, 0, 0), 10).empty());
  EXPECT_TRUE(empty.View(CameraIntrinsics{}, Pose3::Identity()).junctions.empty());

  TriangleMesh tri;
  tri.vertices = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)};
  tri.triangles = {{0, 1, 2}};
  const Model one = Model::FromMesh(tri);
  // Its three boundary edges are lines; its corners are junctions of two lines each.
  EXPECT_EQ(one.lines().size(), 3u);
  ASSERT_EQ(one.junctions().size(), 3u);
  for (const Junction& j : one.junctions()) EXPECT_EQ(j.line_ids.size(), 2u);
  EXPECT_NEAR(one.RayCast(Vec3(0.2, 0.2, 1), Vec3(0, 0, -2)), 1.0, 1e-12);
}

TEST(Features, InvalidMeshIsAnErrorNamingTheSource) {
  TriangleMesh bad;
  bad.vertices = {Vec3(0, 0, 0), Vec3(1, 0, 0)};
  bad.triangles = {{0, 1, 2}};
  try {
    Model::FromMesh(bad, {}, "part.obj");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("part.obj"), std::string::npos);
  }
  ModelOptions o;
  o.feature_angle_rad = 0;
  EXPECT_THROW(Model::FromMesh(MakeBox(Vec3::Zero(), Vec3::Ones()), o), Error);
}

TEST(Features, FlannQueriesMatchBruteForce) {
  TriangleMesh m;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 4; ++j)
      Append(&m, MakeBox(Vec3(2 * i, 2 * j, 0), Vec3(2 * i + 1, 2 * j + 1.5, 0.5 + 0.1 * i)));
  const Model model = Model::FromMesh(m);
  ASSERT_EQ(model.junctions().size(), 20u * 8u);
  const Vec3 q(3.3, 2.7, 0.2);
  std::vector<std::pair<double, int>> all;
  for (const Junction& j : model.junctions()) all.emplace_back((j.position - q).norm(), j.id);
  std::sort(all.begin(), all.end());
  const std::vector<int> nearest = model.NearestJunctions(q, 5);
  ASSERT_EQ(nearest.size(), 5u);
  for (int k = 0; k < 5; ++k) EXPECT_EQ(nearest[k], all[k].second);
  std::vector<int> within = model.JunctionsWithin(q, 1.5);
  std::vector<int> expected;
  for (const auto& [d, id] : all) {
    if (d <= 1.5) expected.push_back(id);
  }
  std::sort(within.begin(), within.end());
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(within, expected);
}

}  // namespace
}  // namespace verge::cad
