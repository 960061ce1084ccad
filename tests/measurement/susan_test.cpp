#include "verge/measurement/susan.hpp"

#include <cmath>

#include "support/test_support.hpp"
#include "verge/common/error.hpp"
#include "verge/common/units.hpp"
#include "vision_test_images.hpp"

namespace verge::measurement {
namespace {

struct StepStats {
  int count = 0;
  double max_position_error = 0;   // px, along the true normal
  double mean_position_error = 0;  // px, signed (bias)
  double max_angle_error_deg = 0;  // normal direction
};

// Straight step through `point` with normal angle `angle_deg` (dark -> bright), statistics
// of the edges more than 6 px from the image border.
StepStats MeasureStep(double angle_deg, const Vec2& point, const SusanOptions& options,
                      double noise = 0.0, int dark = 60, int bright = 180) {
  test::SupersampledCanvas canvas(64, 64, dark);
  const Vec2 n = test::UnitAt(DegToRad(angle_deg));
  canvas.FillHalfPlane(point, n, bright);
  const Image img = canvas.Render(noise, 7);
  const std::vector<EdgePixel> edges = DetectSusanEdges(img, {}, options);
  StepStats s;
  for (const EdgePixel& e : edges) {
    if (e.position.minCoeff() < 6 || e.position.maxCoeff() > 57) continue;
    const double d = n.dot(e.position - point);
    if (std::abs(d) > 2.0) continue;  // not this edge (counted below)
    ++s.count;
    s.max_position_error = std::max(s.max_position_error, std::abs(d));
    s.mean_position_error += d;
    const double a = RadToDeg(std::acos(std::clamp(e.normal.dot(n), -1.0, 1.0)));
    s.max_angle_error_deg = std::max(s.max_angle_error_deg, a);
  }
  if (s.count) s.mean_position_error /= s.count;
  return s;
}

TEST(Susan, MaskIsTheThirtySevenPixelDisc) {
  const auto& mask = SusanMask();
  int inside = 0;
  for (const auto& m : mask) inside += (m[0] * m[0] + m[1] * m[1] <= 3.4 * 3.4);
  EXPECT_EQ(inside, 37);
}

TEST(Susan, FlatImageHasFullUsanAndNoEdges) {
  const Image img(32, 32, 1, 100);
  EXPECT_NEAR(SusanUsanArea(img, 16, 16, 20.0), 37.0, 1e-12);
  EXPECT_TRUE(DetectSusanEdges(img).empty());
}

// Sub-pixel accuracy on area-sampled straight steps at angles covering the octants and
// sub-pixel offsets. Tolerances: the grey-balance position is exact for an axis-aligned
// area-sampled step up to 8-bit rounding; oblique steps sampled bilinearly along the normal
// leave up to ~0.12 px (measured 0.121 px worst case); 0.15 px keeps a margin. The normal
// from the Gaussian-weighted grey moment is within 0.85 deg (measured); 1.5 deg tolerance.
TEST(Susan, StraightStepsAreSubpixelAccurateAtAllAngles) {
  const SusanOptions options;
  for (double a : {0.0, 10.0, 22.5, 30.0, 45.0, 60.0, 77.0, 90.0, 135.0, 200.0, 290.0}) {
    for (double off : {0.0, 0.25, 0.5, 0.8}) {
      SCOPED_TRACE(testing::Message() << "angle " << a << " deg, offset " << off);
      const StepStats s = MeasureStep(a, Vec2(31.6 + off, 32.1 + 0.3 * off), options);
      EXPECT_GE(s.count, 45);  // about one edge pixel per pixel of the 52-px interior length
      EXPECT_LT(s.max_position_error, 0.15);
      EXPECT_LT(std::abs(s.mean_position_error), 0.05);
      EXPECT_LT(s.max_angle_error_deg, 1.5);
    }
  }
}

// The parabola of R alone is biased by up to half a pixel (R is not symmetric about the
// edge); the grey balance removes the bias. Shows why kGreyBalance is the default.
TEST(Susan, GreyBalanceRemovesTheParabolaBias) {
  SusanOptions parabola;
  parabola.subpixel = SusanSubpixel::kParabola;
  double worst_parabola = 0, worst_balance = 0;
  for (double off : {0.0, 0.2, 0.4, 0.6, 0.8}) {
    worst_parabola = std::max(
        worst_parabola, MeasureStep(0.0, Vec2(31.5 + off, 32.0), parabola).max_position_error);
    worst_balance =
        std::max(worst_balance, MeasureStep(0.0, Vec2(31.5 + off, 32.0), {}).max_position_error);
  }
  EXPECT_GT(worst_parabola, 0.2);  // measured 0.25-0.33 px
  EXPECT_LT(worst_balance, 0.05);
}

// The USAN-centroid direction of Smith & Brady is quantised by the nearly binary
// similarity; it still gives the normal to within 15 deg (measured 13 deg).
TEST(Susan, UsanMomentDirectionIsCoarse) {
  SusanOptions o;
  o.direction = SusanDirection::kUsanMoments;
  for (double a : {0.0, 22.5, 30.0, 60.0}) {
    const StepStats s = MeasureStep(a, Vec2(31.6, 32.1), o);
    EXPECT_GE(s.count, 45);
    EXPECT_LT(s.max_angle_error_deg, 15.0) << a;
  }
}

// Grey noise sigma 2 on a contrast of 120 (t = 20): no spurious edge off the step, and
// positions and normals stay close (tolerances: 10x the noise-free ones would be
// generous; measured max 0.35 px, RMS-level bias < 0.03 px, max angle ~3 deg).
TEST(Susan, NoiseRobustness) {
  const SusanOptions options;
  for (double a : {5.0, 33.0, 71.0}) {
    SCOPED_TRACE(testing::Message() << "angle " << a);
    test::SupersampledCanvas canvas(64, 64, 60);
    const Vec2 n = test::UnitAt(DegToRad(a));
    const Vec2 point(32.3, 31.4);
    canvas.FillHalfPlane(point, n, 180);
    const Image img = canvas.Render(2.0, test::TestSeed(11));
    int on = 0, off = 0;
    double sum = 0, worst = 0, worst_angle = 0;
    for (const EdgePixel& e : DetectSusanEdges(img, {}, options)) {
      if (e.position.minCoeff() < 6 || e.position.maxCoeff() > 57) continue;
      const double d = n.dot(e.position - point);
      if (std::abs(d) > 2.0) {
        ++off;
        continue;
      }
      ++on;
      sum += d;
      worst = std::max(worst, std::abs(d));
      worst_angle = std::max(worst_angle, RadToDeg(std::acos(std::min(1.0, e.normal.dot(n)))));
    }
    EXPECT_EQ(off, 0);
    EXPECT_GE(on, 45);
    EXPECT_LT(worst, 0.5);
    EXPECT_LT(std::abs(sum / on), 0.08);
    EXPECT_LT(worst_angle, 5.0);
  }
}

// A bright square's corner: the edges lie on its two sides (within the 0.15 px of the
// step test, plus the corner's own rounding: 1 px near the apex), and both sides are found.
TEST(Susan, CornerEdgesLieOnBothSides) {
  test::SupersampledCanvas canvas(64, 64, 50);
  const Vec2 apex(30.4, 28.7);
  const Vec2 u = test::UnitAt(DegToRad(15.0));
  const Vec2 v = test::UnitAt(DegToRad(105.0));
  canvas.FillWedge(apex, u, v, 200);
  const Image img = canvas.Render();
  int side_u = 0, side_v = 0;
  for (const EdgePixel& e : DetectSusanEdges(img)) {
    const Vec2 q = e.position - apex;
    const double du = std::abs(q.dot(Vec2(-u.y(), u.x())));  // distance to the u side
    const double dv = std::abs(q.dot(Vec2(-v.y(), v.x())));
    const bool near_apex = q.norm() < 4.0;
    ASSERT_LT(std::min(du, dv), near_apex ? 1.5 : 0.15) << e.position.transpose();
    if (!near_apex) (du < dv ? side_u : side_v)++;
  }
  EXPECT_GE(side_u, 15);
  EXPECT_GE(side_v, 15);
}

// Brightness threshold semantics: a step of 8 grey levels is "similar" for t = 20 (no
// edge) and an edge for t = 4.
TEST(Susan, BrightnessThresholdSetsTheContrastSeen) {
  test::SupersampledCanvas canvas(48, 48, 100);
  canvas.FillHalfPlane(Vec2(23.3, 0), Vec2(1, 0), 108);
  const Image img = canvas.Render();
  EXPECT_TRUE(DetectSusanEdges(img).empty());
  SusanOptions low;
  low.brightness_threshold = 4.0;
  EXPECT_GE(DetectSusanEdges(img, {}, low).size(), 30u);
}

// A ROI search returns exactly the full-frame edges inside the ROI.
TEST(Susan, RoiMatchesFullFrame) {
  test::SupersampledCanvas canvas(80, 60, 40);
  canvas.FillWedge(Vec2(35.2, 27.9), test::UnitAt(0.3), test::UnitAt(2.0), 170);
  const Image img = canvas.Render(1.0, 3);
  const PixelRect roi{20, 15, 30, 25};
  SusanSummary summary;
  const std::vector<EdgePixel> in_roi = DetectSusanEdges(img, roi, {}, &summary);
  EXPECT_EQ(summary.edges, static_cast<int>(in_roi.size()));
  std::vector<EdgePixel> expected;
  for (const EdgePixel& e : DetectSusanEdges(img)) {
    if (e.x >= roi.x && e.y >= roi.y && e.x < roi.x + roi.width && e.y < roi.y + roi.height) {
      expected.push_back(e);
    }
  }
  ASSERT_EQ(in_roi.size(), expected.size());
  ASSERT_FALSE(in_roi.empty());
  for (size_t i = 0; i < in_roi.size(); ++i) {
    EXPECT_EQ(in_roi[i].position, expected[i].position);
  }
}

TEST(Susan, BadInputIsAnError) {
  EXPECT_THROW(DetectSusanEdges(Image(10, 10, 3)), Error);
  EXPECT_THROW(DetectSusanEdges(Image()), Error);
  SusanOptions o;
  o.brightness_threshold = 0.0;
  EXPECT_THROW(o.Validate(), Error);
  o = SusanOptions{};
  o.geometric_fraction = 1.5;
  EXPECT_THROW(SusanDetector{o}, Error);
  // A ROI outside the image is simply empty.
  EXPECT_TRUE(DetectSusanEdges(Image(20, 20, 1, 9), PixelRect{100, 100, 10, 10}).empty());
}

}  // namespace
}  // namespace verge::measurement
