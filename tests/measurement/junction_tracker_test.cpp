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
Scene MakeT(const Vec2& x, double through_deg, double stem_deg, double noise,
            std::uint64_t seed) {
  test::SupersampledCanvas c(kSize, kSize, 50);
  const Vec2 t = test::UnitAt(DegToRad(through_deg)), s = test::UnitAt(DegToRad(stem_deg));
  const Vec2 n(-t.y(), t.x());
  const Vec2 side = n.dot(s) > 0 ? n : Vec2(-n);  // the stem's side
  c.AddHalfPlane(x, side, 70);  // 120 on the stem's side
  c.AddWedge(x, t, s, 80);      // 200 between the through line and the stem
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

// Without noise: < 0.15 px (the figure). The line fits are within ~0.05 px on these
// edges (hough_test), and the intersection of lines at >= 40 deg amplifies that by at most
// 1/sin(40 deg) = 1.6.
TEST(JunctionTracker, RenderedJunctionsWithoutNoise) {
  std::vector<Scene> scenes = {
      MakeL({80.37, 79.81}, 12.0, 101.0, 0, 1),   MakeL({78.62, 81.14}, -35.0, 60.0, 0, 1),
      MakeT({80.55, 80.29}, 8.0, 75.0, 0, 1),     MakeT({81.13, 79.4}, 128.0, 200.0, 0, 1),
      MakeX({79.71, 80.66}, 20.0, 95.0, 0, 1),    MakeX({80.2, 80.9}, -10.0, 45.0, 0, 1),
  };
  for (size_t i = 0; i < scenes.size(); ++i) {
    const Scene& s = scenes[i];
    SCOPED_TRACE(testing::Message() << "scene " << i);
    const JunctionDetection d = DetectJunction(s.image, s.junction + kPredictionError,
                                               Rotated(s.branches, 2.0), 0);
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
      const JunctionDetection d = DetectJunction(sc.image, sc.junction + kPredictionError,
                                                 Rotated(sc.branches, -2.0), 0);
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
  const JunctionDetection d =
      DetectJunction(l.image, l.junction, {test::UnitAt(DegToRad(45)), test::UnitAt(DegToRad(135))}, 2);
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
  bad.match_tolerance_deg = 0;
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
