#include "verge/measurement/junction_tracker.hpp"

#include <cmath>

#include "support/test_support.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/error.hpp"
#include "verge/common/units.hpp"
#include "vision_test_images.hpp"

namespace verge::measurement {
namespace {

constexpr int kSize = 160;

struct Scene {
  Image image;
  Vec2 junction;
  std::vector<Vec2> branches;  // true branch directions
};

// L: a bright wedge with its apex at the junction (two lines ending there).
Scene MakeL(const Vec2& x, double a_deg, double b_deg, double noise, std::uint64_t seed) {
  test::SupersampledCanvas c(kSize, kSize, 60);
  const Vec2 a = test::UnitAt(DegToRad(a_deg)), b = test::UnitAt(DegToRad(b_deg));
  c.FillWedge(x, a, b, 190);
  return {c.Render(noise, seed), x, {a, b}};
}

// T: a line through the junction (half-plane edge) and a line ending on it.
Scene MakeT(const Vec2& x, double through_deg, double stem_deg, double noise, std::uint64_t seed) {
  test::SupersampledCanvas c(kSize, kSize, 50);
  const Vec2 t = test::UnitAt(DegToRad(through_deg)), s = test::UnitAt(DegToRad(stem_deg));
  const Vec2 n(-t.y(), t.x());
  const Vec2 side = n.dot(s) > 0 ? n : Vec2(-n);  // the stem's side
  c.AddHalfPlane(x, side, 70);                    // 120 on the stem's side
  c.AddWedge(x, t, s, 80);                        // 200 between the through line and the stem
  return {c.Render(noise, seed), x, {t, Vec2(-t), s}};
}

// X: two lines crossing, four quadrants of alternating grey.
Scene MakeX(const Vec2& x, double a_deg, double b_deg, double noise, std::uint64_t seed) {
  // Quadrants (a, b) 40, (b, -a) 120, (-a, -b) 200, (-b, a) 120, composed exactly as
  // 120 - 80 [side of line a towards b] + 80 [side of line b towards -a].
  test::SupersampledCanvas c(kSize, kSize, 120);
  const Vec2 a = test::UnitAt(DegToRad(a_deg)), b = test::UnitAt(DegToRad(b_deg));
  const Vec2 na(-a.y(), a.x()), nb(-b.y(), b.x());
  c.AddHalfPlane(x, na.dot(b) > 0 ? na : Vec2(-na), -80);
  c.AddHalfPlane(x, nb.dot(-a) > 0 ? nb : Vec2(-nb), 80);
  return {c.Render(noise, seed), x, {a, b, -a, -b}};
}

// The prediction as the CAD model would give it with a slightly wrong pose: 3-4 px off
// and the directions rotated by 2 deg.
std::vector<Vec2> Rotated(const std::vector<Vec2>& dirs, double deg) {
  const Eigen::Rotation2Dd r(DegToRad(deg));
  std::vector<Vec2> out;
  for (const Vec2& d : dirs) out.push_back(r * d);
  return out;
}

const Vec2 kPredictionError(3.2, -2.6);

// Without noise: < 0.15 px (the required figure). The line fits are within ~0.05 px on these
// edges (hough_test), and the intersection of lines at >= 40 deg amplifies that by at most
// 1/sin(40 deg) = 1.6.
TEST(JunctionTracker, RenderedJunctionsWithoutNoise) {
  std::vector<Scene> scenes = {
      MakeL({80.37, 79.81}, 12.0, 101.0, 0, 1), MakeL({78.62, 81.14}, -35.0, 60.0, 0, 1),
      MakeT({80.55, 80.29}, 8.0, 75.0, 0, 1),   MakeT({81.13, 79.4}, 128.0, 200.0, 0, 1),
      MakeX({79.71, 80.66}, 20.0, 95.0, 0, 1),  MakeX({80.2, 80.9}, -10.0, 45.0, 0, 1),
  };
  for (size_t i = 0; i < scenes.size(); ++i) {
    const Scene& s = scenes[i];
    SCOPED_TRACE(testing::Message() << "scene " << i);
    const JunctionDetection d =
        DetectJunction(s.image, s.junction + kPredictionError, Rotated(s.branches, 2.0), 0);
    ASSERT_TRUE(d.found()) << d.BriefReport();
    EXPECT_LT((d.pixel - s.junction).norm(), 0.15) << d.BriefReport();
    EXPECT_GT(d.confidence, 0.3);
    EXPECT_GT(d.covariance.determinant(), 0.0);
    EXPECT_LT(std::sqrt(d.covariance.trace()), 0.2);
  }
}

// Grey noise sigma 2 (contrast 70-130): < 0.3 px over several seeds.
TEST(JunctionTracker, RenderedJunctionsWithNoise) {
  const std::uint64_t seed = test::TestSeed(2024);
  SCOPED_TRACE(test::SeedTrace(seed));
  for (int trial = 0; trial < 4; ++trial) {
    const std::uint64_t s = DeriveSeed(seed, trial);
    std::vector<Scene> scenes = {MakeL({80.37, 79.81}, 12.0, 101.0, 2.0, s),
                                 MakeT({80.55, 80.29}, 8.0, 75.0, 2.0, s),
                                 MakeX({79.71, 80.66}, 20.0, 95.0, 2.0, s)};
    for (size_t i = 0; i < scenes.size(); ++i) {
      SCOPED_TRACE(testing::Message() << "trial " << trial << " scene " << i);
      const Scene& sc = scenes[i];
      const JunctionDetection d =
          DetectJunction(sc.image, sc.junction + kPredictionError, Rotated(sc.branches, -2.0), 0);
      ASSERT_TRUE(d.found()) << d.BriefReport();
      EXPECT_LT((d.pixel - sc.junction).norm(), 0.3) << d.BriefReport();
    }
  }
}

TEST(JunctionTracker, TooFewLines) {
  test::SupersampledCanvas c(kSize, kSize, 50);
  c.FillHalfPlane(Vec2(80.3, 80), Vec2(1, 0.2), 200);
  const JunctionDetection d =
      DetectJunction(c.Render(), Vec2(80, 80), {Vec2(0.2, -1).normalized(), Vec2(1, 0)}, 2);
  EXPECT_EQ(d.status, JunctionStatus::kTooFewLines) << d.BriefReport();
  // A single predicted direction cannot make a junction either.
  const Scene l = MakeL({80.4, 79.8}, 0.0, 90.0, 0, 1);
  EXPECT_EQ(DetectJunction(l.image, l.junction, {Vec2(1, 0), Vec2(-1, 0)}, 1).status,
            JunctionStatus::kTooFewLines);
}

TEST(JunctionTracker, MismatchedDirections) {
  const Scene l = MakeL({80.4, 79.8}, 0.0, 90.0, 0, 1);
  const JunctionDetection d = DetectJunction(
      l.image, l.junction, {test::UnitAt(DegToRad(45)), test::UnitAt(DegToRad(135))}, 2);
  EXPECT_EQ(d.status, JunctionStatus::kLinesDoNotMatch) << d.BriefReport();
  // 12 deg off is beyond the default 10 deg tolerance; 8 deg is within.
  EXPECT_EQ(DetectJunction(l.image, l.junction, Rotated(l.branches, 12.0), 2).status,
            JunctionStatus::kLinesDoNotMatch);
  EXPECT_TRUE(DetectJunction(l.image, l.junction, Rotated(l.branches, 8.0), 2).found());
}

TEST(JunctionTracker, LinesMeetingOutsideTheWindow) {
  // Two lines crossing at (20, 80); the window around (100, 80) sees both but not the
  // crossing.
  const Scene x = MakeX({20.3, 80.2}, 15.0, -15.0, 0, 1);
  JunctionTrackerOptions o;
  o.window_half_size_px = 30;
  const JunctionDetection d = DetectJunction(x.image, Vec2(100, 80), x.branches, 2, o);
  EXPECT_EQ(d.status, JunctionStatus::kOutsideWindow) << d.BriefReport();
}

TEST(JunctionTracker, OutsideImageAndNoEdges) {
  const Image flat(kSize, kSize, 1, 90);
  EXPECT_EQ(DetectJunction(flat, Vec2(-5, 10), {Vec2(1, 0), Vec2(0, 1)}, 2).status,
            JunctionStatus::kOutsideImage);
  EXPECT_EQ(DetectJunction(flat, Vec2(80, 80), {Vec2(1, 0), Vec2(0, 1)}, 2).status,
            JunctionStatus::kNoEdges);
  EXPECT_THROW(DetectJunction(Image(10, 10, 3), Vec2(5, 5), {}, 0), Error);
  JunctionTrackerOptions bad;
  bad.match_tolerance_rad = 0;
  EXPECT_THROW(DetectJunction(flat, Vec2(80, 80), {}, 0, bad), Error);
}

// The CAD overload merges the two branches of a through line by line id.
TEST(JunctionTracker, VisibleJunctionOverload) {
  const Scene t = MakeT({80.55, 80.29}, 8.0, 75.0, 0, 1);
  cad::VisibleJunction vj;
  vj.pixel = t.junction + kPredictionError;
  vj.branch_directions_px = t.branches;
  vj.branch_line_ids = {4, 4, 9};
  vj.branch_lengths_px = {60, 60, 60};
  vj.lines_in_window = 2;
  const JunctionDetection d = DetectJunction(t.image, vj);
  ASSERT_TRUE(d.found()) << d.BriefReport();
  EXPECT_LT((d.pixel - t.junction).norm(), 0.15);
  EXPECT_EQ(d.matched_lines.size(), 2u);
}

}  // namespace
}  // namespace verge::measurement

// Real photograph: frame 0 of ViSP's textured-cube sequence (Debian visp-images-data),
// with ViSP's own initial pose (mbt/cube.0.pos, converted to world_T_cam in
// datasets/visp_cube/pose_image0000.txt) and camera (cube.xml -> camera.yaml). The
// prediction projects the cube's corners and edges directly (no CAD module needed).
#include <fstream>

#include "verge/common/camera.hpp"

namespace verge::measurement {
namespace {

const char* kVispFrame = "/usr/share/visp-images-data/ViSP-images/mbt/cube/image0000.pgm";

TEST(JunctionTracker, RealVispCubeFrame) {
  if (!std::ifstream(kVispFrame)) GTEST_SKIP() << "visp-images-data is not installed";
  const Image image = ReadImage(kVispFrame);
  const CameraIntrinsics camera = ReadCameraYaml(test::DatasetPath("visp_cube/camera.yaml"));
  std::ifstream pose_file(test::DatasetPath("visp_cube/pose_image0000.txt"));
  std::string pose_text;
  std::getline(pose_file, pose_text);
  const Pose3 cam_T_world = ParsePose(pose_text).inverse();
  const double s = 0.084;
  const std::vector<Vec3> corners = {{0, 0, 0}, {-s, 0, 0}, {-s, s, 0}, {0, s, 0},
                                     {0, 0, s}, {-s, 0, s}, {-s, s, s}, {0, s, s}};
  const std::vector<std::array<int, 2>> edges = {{0, 1}, {1, 2}, {2, 3}, {3, 0}, {4, 5}, {5, 6},
                                                 {6, 7}, {7, 4}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
  std::vector<Vec2> px;
  for (const Vec3& c : corners) px.push_back(*camera.Project(cam_T_world * c));
  const int hidden = 2;  // the far corner (largest depth), seen through no face
  // Corner positions measured by hand on 16x zooms of the frame (+-0.5 px on the sharp
  // silhouette corners, +-1 px on the textured front corner 4 and the faint corner 6).
  struct Truth {
    int corner;
    Vec2 px;
  };
  const std::vector<Truth> truth = {{0, {361.0, 350.8}}, {1, {315.0, 292.2}}, {4, {366.5, 293.8}},
                                    {5, {314.7, 233.7}}, {6, {385.5, 203.3}}, {7, {443.4, 254.7}}};
  const JunctionTrackerOptions options;
  const PixelRect frame = PixelRect::Full(image);
  int found = 0;
  for (const Truth& t : truth) {
    std::vector<Vec2> dirs;
    for (const auto& e : edges) {
      if (e[0] == hidden || e[1] == hidden) continue;
      if (e[0] == t.corner) dirs.push_back((px[e[1]] - px[e[0]]).normalized());
      if (e[1] == t.corner) dirs.push_back((px[e[0]] - px[e[1]]).normalized());
    }
    // Visible edges with a piece in the window (sampled every px).
    const PixelRect window =
        PixelRect::Around(px[t.corner], options.window_half_size_px).Intersect(frame);
    int in_window = 0;
    for (const auto& e : edges) {
      if (e[0] == hidden || e[1] == hidden) continue;
      const double len = (px[e[1]] - px[e[0]]).norm();
      bool inside = false;
      for (double u = 0; u <= len && !inside; u += 1.0) {
        inside = window.Contains(px[e[0]] + u / len * (px[e[1]] - px[e[0]]));
      }
      in_window += inside;
    }
    const JunctionDetection d = DetectJunction(image, px[t.corner], dirs, in_window, options);
    SCOPED_TRACE(testing::Message() << "corner " << t.corner << ": " << d.BriefReport());
    // The prediction from ViSP's pose is 2-4.5 px off everywhere (checked: the detections
    // agree with the hand measurements far better than with it).
    EXPECT_LT((px[t.corner] - t.px).norm(), 5.0);
    if (!d.found()) continue;
    ++found;
    // Hand-measurement uncertainty (<= 1 px) plus the tracker's error on blurred, textured
    // real corners: 1.5 px.
    EXPECT_LT((d.pixel - t.px).norm(), 1.5);
  }
  // 4 of these 6 are found with the default options (t = 20): 0, 4, 5, 7. Corner 1's lower
  // edge (cube face against its shadow) and corner 6 (grey top face against the bright
  // wall) are below the brightness threshold; see docs/vision.md.
  EXPECT_GE(found, 4);
}

}  // namespace
}  // namespace verge::measurement
