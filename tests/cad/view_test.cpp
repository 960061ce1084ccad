// Per-view predictions: a cube seen from a corner direction, occlusion by a plate,
// distortion, windows.
#include <set>

#include "support/test_support.hpp"
#include "verge/cad/model.hpp"

namespace verge::cad {
namespace {

CameraIntrinsics Camera() {
  CameraIntrinsics c;
  c.width = 640;
  c.height = 480;
  c.fx = c.fy = 500;
  c.cx = 319.5;
  c.cy = 239.5;
  return c;
}

// A unit cube seen from a generic direction on the (1, 1, 1) side: 7 of its 8 corners
// and 9 of its 12 edges are visible (the far corner and its three edges are hidden).
TEST(View, CubeFromACornerSees7JunctionsAnd9Lines) {
  const Model cube = Model::FromMesh(MakeBox(Vec3(0, 0, 0), Vec3(1, 1, 1)));
  const Pose3 world_T_cam = CameraLookingAt(Vec3(3.0, 2.6, 2.2), Vec3(0.5, 0.5, 0.5));
  const CameraIntrinsics camera = Camera();
  const ViewResult view = cube.View(camera, world_T_cam);
  EXPECT_EQ(view.lines_in_image, 9);
  ASSERT_EQ(view.junctions.size(), 7u);
  std::set<int> ids;
  for (const VisibleJunction& v : view.junctions) {
    const Vec3 p = cube.junctions()[v.junction_id].position;
    EXPECT_GT((p - Vec3(0, 0, 0)).norm(), 0.5);  // the hidden corner is the origin
    // The predicted pixel is the projection of the junction.
    const Vec3 p_cam = world_T_cam.inverse() * p;
    EXPECT_THAT(v.pixel, test::IsNearVector(*camera.Project(p_cam), 1e-9));
    EXPECT_NEAR(v.depth_m, p_cam.z(), 1e-12);
    EXPECT_GE(v.branch_line_ids.size(), 2u);
    // Silhouette corners have 2 visible branches, the near corner 3.
    EXPECT_LE(v.branch_line_ids.size(), 3u);
    ids.insert(v.junction_id);
    // Branch directions are unit and point along the projected lines.
    for (size_t b = 0; b < v.branch_line_ids.size(); ++b) {
      EXPECT_NEAR(v.branch_directions_px[b].norm(), 1.0, 1e-9);
      EXPECT_GT(v.branch_lengths_px[b], 10.0);
    }
  }
  EXPECT_EQ(ids.size(), 7u);
  // Every visible segment lies on the projection of its 3D line: its end points are
  // within a pixel of the projected infinite line (no distortion).
  for (const ImageSegment& s : view.segments) {
    const FeatureLine& l = cube.lines()[s.line_id];
    const Vec2 a = *camera.Project(world_T_cam.inverse() * l.a);
    const Vec2 b = *camera.Project(world_T_cam.inverse() * l.b);
    const Vec2 n = Vec2(-(b - a).y(), (b - a).x()).normalized();
    EXPECT_LT(std::abs((s.a - a).dot(n)), 1e-6);
    EXPECT_LT(std::abs((s.b - a).dot(n)), 1e-6);
  }
}

TEST(View, JunctionBehindAPlateIsHidden) {
  TriangleMesh scene = MakeBox(Vec3(0, 0, 0), Vec3(1, 1, 1));
  const Pose3 world_T_cam = CameraLookingAt(Vec3(3.0, 2.6, 2.2), Vec3(0.5, 0.5, 0.5));
  const Model open = Model::FromMesh(scene);
  ASSERT_EQ(open.View(Camera(), world_T_cam).junctions.size(), 7u);
  // A large plate half-way between the camera and the cube hides everything behind it.
  const Vec3 mid = 0.5 * (Vec3(3.0, 2.6, 2.2) + Vec3(0.5, 0.5, 0.5));
  Append(&scene, MakeBox(mid - Vec3(0.6, 0.6, 0.6), mid + Vec3(0.6, 0.6, 0.6)));
  const Model blocked = Model::FromMesh(scene);
  const ViewResult view = blocked.View(Camera(), world_T_cam);
  for (const VisibleJunction& v : view.junctions) {
    // Only the occluder's own corners remain.
    EXPECT_GT((blocked.junctions()[v.junction_id].position - mid).norm(), 0.5);
    EXPECT_LT((blocked.junctions()[v.junction_id].position - mid).norm(), 1.1);
  }
  // The cube's near corner (1, 1, 1) is in the image but occluded.
  for (const Junction& j : blocked.junctions()) {
    if ((j.position - Vec3(1, 1, 1)).norm() < 1e-9) {
      EXPECT_FALSE(blocked.IsVisible(Vec3(3.0, 2.6, 2.2), j.position));
    }
  }
}

TEST(View, PartlyHiddenLineIsSplitIntoVisiblePieces) {
  // A long bar along x seen from the front with a post in front of its middle: its front
  // edges are cut into two pieces each.
  TriangleMesh scene = MakeBox(Vec3(-1, 0, 0), Vec3(1, 0.1, 0.1));
  Append(&scene, MakeBox(Vec3(-0.1, -1, -0.5), Vec3(0.1, -0.9, 0.6)));
  const Model model = Model::FromMesh(scene);
  const Pose3 world_T_cam = CameraLookingAt(Vec3(0, -3, 0.05), Vec3(0, 0, 0.05));
  const ViewResult view = model.View(Camera(), world_T_cam);
  int pieces_of_long_lines = 0;
  for (const ImageSegment& s : view.segments) {
    const FeatureLine& l = model.lines()[s.line_id];
    if (l.length() > 1.9) {
      ++pieces_of_long_lines;
      // Each piece stops at the post's silhouette, within a pixel: the post spans
      // x in [-0.1, 0.1] at depth 2 m -> u = 319.5 -+ 0.1 * 500 / 2.0.
      const double inner =
          std::abs(s.a.x() - 319.5) < std::abs(s.b.x() - 319.5) ? s.a.x() : s.b.x();
      EXPECT_NEAR(std::abs(inner - 319.5), 25.0, 1.0);
    }
  }
  // Two front edges visible (top and bottom), two pieces each.
  EXPECT_EQ(pieces_of_long_lines, 4);
}

TEST(View, DistortedPixelsAndWindowCounts) {
  const Model cube = Model::FromMesh(MakeBox(Vec3(0, 0, 0), Vec3(1, 1, 1)));
  CameraIntrinsics camera = Camera();
  camera.distortion = {-0.2, 0.05, 0.001, -0.001, 0.0};
  const Pose3 world_T_cam = CameraLookingAt(Vec3(3.0, 2.6, 2.2), Vec3(0.5, 0.5, 0.5));
  ViewOptions options;
  options.window_half_size_px = 20;
  const ViewResult view = cube.View(camera, world_T_cam, options);
  ASSERT_EQ(view.junctions.size(), 7u);
  for (const VisibleJunction& v : view.junctions) {
    const Vec3 p = cube.junctions()[v.junction_id].position;
    EXPECT_THAT(v.pixel, test::IsNearVector(*camera.Project(world_T_cam.inverse() * p), 1e-9));
    // A 40 px window around a cube corner contains exactly the corner's visible lines.
    EXPECT_EQ(v.lines_in_window, static_cast<int>(v.branch_line_ids.size()));
  }
}

TEST(View, NothingBehindTheCamera) {
  const Model cube = Model::FromMesh(MakeBox(Vec3(0, 0, 0), Vec3(1, 1, 1)));
  const Pose3 away = CameraLookingAt(Vec3(3.0, 2.6, 2.2), Vec3(6, 5, 4));
  const ViewResult view = cube.View(Camera(), away);
  EXPECT_TRUE(view.junctions.empty());
  EXPECT_TRUE(view.segments.empty());
  EXPECT_EQ(view.lines_in_image, 0);
}

}  // namespace
}  // namespace verge::cad
