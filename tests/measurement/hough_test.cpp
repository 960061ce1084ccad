#include "verge/measurement/hough.hpp"

#include <cmath>

#include "support/test_support.hpp"
#include "verge/common/error.hpp"
#include "verge/common/units.hpp"
#include "vision_test_images.hpp"

namespace verge::measurement {
namespace {

struct TrueLine {
  double rho;    // px from the image origin
  double theta;  // rad in [0, pi)
};

// Line through a and b as (rho, theta), theta in [0, pi).
TrueLine LineThrough(const Vec2& a, const Vec2& b) {
  const Vec2 d = (b - a).normalized();
  double theta = std::atan2(d.x(), -d.y());  // normal = d rotated by -90 deg
  if (theta < 0) theta += M_PI;
  if (theta >= M_PI) theta -= M_PI;
  return {Vec2(std::cos(theta), std::sin(theta)).dot(a), theta};
}

// Differences of a detected line to a true one, with the (rho, theta) ~ (-rho, theta+pi)
// equivalence handled.
void LineErrors(const HoughLine& l, const TrueLine& t, double* drho, double* dtheta) {
  double dt = std::abs(l.theta - t.theta);
  double dr = std::abs(l.rho - t.rho);
  if (dt > M_PI / 2) {
    dt = M_PI - dt;
    dr = std::abs(l.rho + t.rho);
  }
  *drho = dr;
  *dtheta = dt;
}

TEST(Hough, ChordLengthIsTheMaskOfFig5) {
  const PixelRect frame{0, 0, 640, 480};
  EXPECT_NEAR(ChordLength(frame, 0.0, 0.0), 480.0, 1e-9);
  EXPECT_NEAR(ChordLength(frame, 0.0, M_PI / 2), 640.0, 1e-9);
  // Through the centre along the diagonal: 800 px, the paper's r for 640x480.
  EXPECT_NEAR(ChordLength(frame, 0.0, std::atan2(640.0, -480.0)), 800.0, 1e-9);
  EXPECT_NEAR(ChordLength(frame, 330.0, 0.0), 0.0, 1e-12);  // misses the frame
  // Near a corner the chord shrinks linearly: 45 deg line at distance h from the corner.
  const PixelRect square{0, 0, 100, 100};
  const double corner = 50.0 * std::sqrt(2.0);
  EXPECT_NEAR(ChordLength(square, corner - 10.0, M_PI / 4), 20.0, 1e-9);
}

// A triangle and a quadrilateral: exactly their k sides, each within 0.2 px and 0.2 deg
// after the TLS refinement (the edge pixels are within ~0.1 px; ~50-100 of them average
// the position error down; 0.2 is the required figure with a margin for the corners).
TEST(Hough, FindsTheKLinesOfPolygonsSubpixel) {
  const std::vector<std::vector<Vec2>> polygons = {
      {{30.3, 25.6}, {128.9, 40.2}, {61.7, 104.4}},
      {{20.2, 20.7}, {135.6, 31.1}, {122.4, 101.9}, {35.5, 92.8}},
  };
  for (const auto& poly : polygons) {
    test::SupersampledCanvas canvas(160, 128, 70);
    canvas.FillPolygon(poly, 190);
    const Image img = canvas.Render();
    const std::vector<EdgePixel> edges = DetectSusanEdges(img);
    const PixelRect roi = PixelRect::Full(img);
    const int k = static_cast<int>(poly.size());
    HoughSummary summary;
    const std::vector<HoughLine> lines = DetectLines(edges, roi, k, {}, &summary);
    ASSERT_EQ(static_cast<int>(lines.size()), k) << summary.BriefReport();
    for (int i = 0; i < k; ++i) {
      const TrueLine t = LineThrough(poly[i], poly[(i + 1) % k]);
      double best_r = 1e9, best_t = 1e9;
      for (const HoughLine& l : lines) {
        double dr, dt;
        LineErrors(l, t, &dr, &dt);
        if (dr + RadToDeg(dt) < best_r + RadToDeg(best_t)) {
          best_r = dr;
          best_t = dt;
        }
      }
      EXPECT_LT(best_r, 0.2) << "side " << i;
      EXPECT_LT(RadToDeg(best_t), 0.2) << "side " << i;
    }
    for (const HoughLine& l : lines) {
      EXPECT_GT(l.support, 40);
      EXPECT_LT(l.rms_px, 0.15);
      EXPECT_NEAR(l.direction.dot(l.normal()), 0.0, 1e-12);
      EXPECT_NEAR(l.Distance(l.point), 0.0, 1e-9);
    }
  }
}

// The paper's reason for the mask (Fig. 5): in a 97x97 window, a short real line cutting
// a corner (chord ~27 px, fully covered) against dashed clutter along the diagonal (more
// edge pixels in total, spread over a 137-px chord). Raw votes pick the clutter; votes
// divided by the chord pick the real line.
TEST(Hough, NormalisationLetsAShortCornerLineWin) {
  test::SupersampledCanvas canvas(97, 97, 60);
  const Vec2 diag = Vec2(1, 1).normalized();
  const Vec2 normal(-diag.y(), diag.x());  // points to the bottom-left corner
  const Vec2 centre(48, 48);
  // The corner line: parallel to the diagonal, 55 px from the centre.
  canvas.FillHalfPlane(centre + 55.3 * normal, normal, 180);
  // Dashes 11 px long, 8 px wide, every 14 px along the diagonal.
  for (double s = -63; s <= 63; s += 14) {
    const Vec2 c = centre + s * diag;
    canvas.FillPolygon({c - 5.5 * diag - 4 * normal, c + 5.5 * diag - 4 * normal,
                        c + 5.5 * diag + 4 * normal, c - 5.5 * diag + 4 * normal},
                       180);
  }
  const Image img = canvas.Render();
  const PixelRect roi = PixelRect::Full(img);
  const std::vector<EdgePixel> edges = DetectSusanEdges(img);
  HoughOptions raw;
  raw.normalise = false;
  raw.max_gap_px = 500;  // judge the accumulators alone, not the run-length refinement
  HoughOptions normalised = raw;
  normalised.normalise = true;
  const std::vector<HoughLine> r = DetectLines(edges, roi, 1, raw);
  const std::vector<HoughLine> n = DetectLines(edges, roi, 1, normalised);
  ASSERT_EQ(r.size(), 1u);
  ASSERT_EQ(n.size(), 1u);
  const double true_corner = normal.dot(centre + 55.3 * normal);
  auto offset_from_corner_line = [&](const HoughLine& l) {
    return std::abs(normal.dot(l.point) - true_corner);
  };
  EXPECT_GT(offset_from_corner_line(r[0]), 40.0);  // the raw accumulator: the clutter
  EXPECT_LT(offset_from_corner_line(n[0]), 0.3);   // the normalised one: the corner line
  EXPECT_GT(r[0].votes, n[0].votes);               // the clutter had more raw votes
}

TEST(Hough, EdgeCasesAndBadInput) {
  const PixelRect roi{0, 0, 50, 50};
  EXPECT_TRUE(DetectLines({}, roi, 3).empty());
  EXPECT_THROW(DetectLines({}, roi, -1), Error);
  EXPECT_THROW(DetectLines({}, PixelRect{}, 1), Error);
  HoughOptions bad;
  bad.theta_step_rad = 0;
  EXPECT_THROW(bad.Validate(), Error);
  // Fewer lines than asked: only real ones are returned.
  test::SupersampledCanvas canvas(64, 64, 50);
  canvas.FillHalfPlane(Vec2(31.3, 0), Vec2(1, 0.1), 200);
  const Image img = canvas.Render();
  const std::vector<HoughLine> lines = DetectLines(DetectSusanEdges(img), PixelRect::Full(img), 4);
  EXPECT_EQ(lines.size(), 1u);
  HoughLine fit;
  EXPECT_FALSE(FitLineTls({Vec2(1, 1), Vec2(1, 1)}, &fit));
}

}  // namespace
}  // namespace verge::measurement
