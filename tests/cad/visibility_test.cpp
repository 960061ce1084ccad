// Ray casts and visibility (CGAL AABB tree) against brute-force Moller-Trumbore ray-
// triangle tests on small random meshes.
#include <limits>

#include "support/test_support.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/random.hpp"

namespace verge::cad {
namespace {

// Moller & Trumbore (1997): distance t along origin + t * dir (dir unit) to triangle abc,
// or +inf.
double RayTriangle(const Vec3& o, const Vec3& dir, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 e1 = b - a, e2 = c - a;
  const Vec3 p = dir.cross(e2);
  const double det = e1.dot(p);
  if (std::abs(det) < 1e-14) return std::numeric_limits<double>::infinity();
  const Vec3 s = o - a;
  const double u = s.dot(p) / det;
  if (u < 0 || u > 1) return std::numeric_limits<double>::infinity();
  const Vec3 q = s.cross(e1);
  const double v = dir.dot(q) / det;
  if (v < 0 || u + v > 1) return std::numeric_limits<double>::infinity();
  const double t = e2.dot(q) / det;
  return t > 0 ? t : std::numeric_limits<double>::infinity();
}

double BruteRayCast(const TriangleMesh& m, const Vec3& o, const Vec3& dir) {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& f : m.triangles) {
    best =
        std::min(best, RayTriangle(o, dir, m.vertices[f[0]], m.vertices[f[1]], m.vertices[f[2]]));
  }
  return best;
}

TriangleMesh RandomTriangles(Rng& rng, int n) {
  TriangleMesh m;
  for (int i = 0; i < n; ++i) {
    const Vec3 c(Uniform(rng, -1, 1), Uniform(rng, -1, 1), Uniform(rng, -1, 1));
    for (int k = 0; k < 3; ++k) {
      m.vertices.push_back(
          c + 0.4 * Vec3(Uniform(rng, -1, 1), Uniform(rng, -1, 1), Uniform(rng, -1, 1)));
    }
    m.triangles.push_back({3 * i, 3 * i + 1, 3 * i + 2});
  }
  return m;
}

TEST(Visibility, RayCastMatchesBruteForce) {
  const std::uint64_t seed = test::TestSeed(11);
  SCOPED_TRACE(test::SeedTrace(seed));
  Rng rng(seed);
  int hits = 0, total = 0;
  for (int mesh_index = 0; mesh_index < 5; ++mesh_index) {
    const Model model = Model::FromMesh(RandomTriangles(rng, 40));
    const TriangleMesh& m = model.mesh();
    for (int r = 0; r < 200; ++r) {
      const Vec3 o(Uniform(rng, -3, 3), Uniform(rng, -3, 3), Uniform(rng, -3, 3));
      const Vec3 target(Uniform(rng, -1, 1), Uniform(rng, -1, 1), Uniform(rng, -1, 1));
      const Vec3 dir = (target - o).normalized();
      const double expected = BruteRayCast(m, o, dir);
      const double got = model.RayCast(o, 2.5 * dir);  // direction need not be unit
      ++total;
      if (std::isinf(expected)) {
        EXPECT_LT(got, 0);
      } else {
        ++hits;
        // Both are double-precision intersections of the same triangles.
        EXPECT_NEAR(got, expected, 1e-9);
      }
      // Visibility of the target point against the brute-force first hit.
      const double to_target = (target - o).norm();
      const double eps = 2e-3;
      const bool expected_visible = !(expected < to_target - eps);
      // Skip the measure-zero cases where a hit lies within 1e-9 of the cut-off.
      if (std::abs(expected - (to_target - eps)) > 1e-9) {
        EXPECT_EQ(model.IsVisible(o, target, eps), expected_visible);
      }
    }
  }
  EXPECT_GT(hits, total / 10);      // the test exercises hits ...
  EXPECT_LT(hits, total * 9 / 10);  // ... and misses
}

TEST(Visibility, PointOnTheSurfaceIsVisibleFromOutside) {
  // A junction lies on the surfaces; hits at the target itself do not occlude.
  const Model box = Model::FromMesh(MakeBox(Vec3(0, 0, 0), Vec3(1, 1, 1)));
  EXPECT_TRUE(box.IsVisible(Vec3(3, 2, 2), Vec3(1, 1, 1)));   // near corner
  EXPECT_FALSE(box.IsVisible(Vec3(3, 2, 2), Vec3(0, 0, 0)));  // far corner, behind the box
  EXPECT_TRUE(box.IsVisible(Vec3(3, 0.5, 0.5), Vec3(1, 0.5, 0.5)));
  EXPECT_FALSE(box.IsVisible(Vec3(3, 0.5, 0.5), Vec3(0, 0.5, 0.5)));
  EXPECT_NEAR(box.RayCast(Vec3(3, 0.5, 0.5), Vec3(-1, 0, 0)), 2.0, 1e-12);
}

}  // namespace
}  // namespace verge::cad
