// Synthetic test images for the vision tests and benchmarks: convex polygons painted with
// exact area sampling (anti-aliased), so that the true edge positions are known to ~0.01 px.
//
// Why not cv::fillPoly at 8x + INTER_AREA: fillPoly fills the boundary sub-pixels on both
// sides (a pixel whose centre is up to half a sub-pixel outside is filled), which moves
// every edge outward by 1/16 px and quantises it to 1/8 px: a bias as large as the
// accuracy the tests must show. Here each pixel on a boundary is sampled on a 32x32 grid
// against the half-planes of the polygon.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include "verge/common/geometry.hpp"
#include "verge/common/image.hpp"
#include "verge/common/random.hpp"

namespace verge::test {

class SupersampledCanvas {
 public:
  static constexpr int kSamples = 32;  // per axis, on boundary pixels
  SupersampledCanvas(int width, int height, double background)
      : width_(width), height_(height), grey_(static_cast<size_t>(width) * height, background) {}

  // Paints a convex polygon (vertices in pixel coordinates, pixel centres at integers,
  // either winding) with grey level `grey`, blending boundary pixels by their coverage.
  // Exact on a uniform background; where two painted boundaries share pixels the painter's
  // blend is not (use the Add* forms to compose shapes exactly).
  void FillPolygon(const std::vector<Vec2>& vertices, double grey) { Paint(vertices, grey, false); }
  // Adds `delta` times the coverage: exact composition of overlapping shapes (area
  // sampling is linear in the indicator functions).
  void AddPolygon(const std::vector<Vec2>& vertices, double delta) { Paint(vertices, delta, true); }
  void AddHalfPlane(const Vec2& point, const Vec2& normal, double delta) {
    AddPolygon(HalfPlane(point, normal), delta);
  }
  void AddWedge(const Vec2& apex, const Vec2& a, const Vec2& b, double delta) {
    AddPolygon(Wedge(apex, a, b, 4000), delta);
  }

 private:
  void Paint(const std::vector<Vec2>& vertices, double grey, bool add) {
    const size_t n = vertices.size();
    if (n < 3) return;
    // Half-planes a . p + b >= 0, oriented inward.
    double area2 = 0;
    for (size_t i = 0; i < n; ++i) {
      const Vec2& p = vertices[i];
      const Vec2& q = vertices[(i + 1) % n];
      area2 += p.x() * q.y() - q.x() * p.y();
    }
    const double orient = area2 > 0 ? 1.0 : -1.0;
    std::vector<Vec2> a(n);
    std::vector<double> b(n);
    Vec2 lo = vertices[0], hi = vertices[0];
    for (size_t i = 0; i < n; ++i) {
      const Vec2& p = vertices[i];
      const Vec2& q = vertices[(i + 1) % n];
      const Vec2 d = (q - p).normalized();
      a[i] = orient * Vec2(-d.y(), d.x());
      b[i] = -a[i].dot(p);
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    const int x0 = std::max(0, static_cast<int>(std::floor(lo.x())));
    const int y0 = std::max(0, static_cast<int>(std::floor(lo.y())));
    const int x1 = std::min(width_ - 1, static_cast<int>(std::ceil(hi.x())));
    const int y1 = std::min(height_ - 1, static_cast<int>(std::ceil(hi.y())));
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        bool inside = true, boundary = false;
        for (size_t i = 0; i < n; ++i) {
          const double s = a[i].x() * x + a[i].y() * y + b[i];
          if (s < -0.71) {
            inside = false;
            break;
          }
          if (s < 0.71) boundary = true;
        }
        if (!inside) continue;
        double coverage = 1.0;
        if (boundary) {
          int count = 0;
          for (int sy = 0; sy < kSamples; ++sy) {
            for (int sx = 0; sx < kSamples; ++sx) {
              const double px = x - 0.5 + (sx + 0.5) / kSamples;
              const double py = y - 0.5 + (sy + 0.5) / kSamples;
              bool in = true;
              for (size_t i = 0; i < n && in; ++i) in = a[i].x() * px + a[i].y() * py + b[i] >= 0;
              count += in;
            }
          }
          coverage = count / static_cast<double>(kSamples * kSamples);
        }
        double& g = grey_[static_cast<size_t>(y) * width_ + x];
        g = add ? g + grey * coverage : g * (1.0 - coverage) + grey * coverage;
      }
    }
  }
  std::vector<Vec2> HalfPlane(const Vec2& point, const Vec2& normal) const {
    const Vec2 n = normal.normalized();
    const Vec2 d(-n.y(), n.x());
    const double big = 4.0 * (width_ + height_);
    return {point - big * d, point + big * d, point + big * d + big * n, point - big * d + big * n};
  }
  static std::vector<Vec2> Wedge(const Vec2& apex, const Vec2& a, const Vec2& b, double reach) {
    return {apex, apex + reach * a.normalized(), apex + reach * (a.normalized() + b.normalized()),
            apex + reach * b.normalized()};
  }

 public:
  // Half-plane {p : n . (p - point) >= 0}, filled.
  void FillHalfPlane(const Vec2& point, const Vec2& normal, double grey) {
    FillPolygon(HalfPlane(point, normal), grey);
  }

  // Wedge with apex `apex` between directions a and b (convex angle < 180 deg).
  void FillWedge(const Vec2& apex, const Vec2& a, const Vec2& b, double grey, double reach = 4000) {
    FillPolygon(Wedge(apex, a, b, reach), grey);
  }

  // 8-bit image, with optional Gaussian grey noise (deterministic for a seed).
  Image Render(double noise_sigma = 0.0, std::uint64_t seed = 1) const {
    Image img(width_, height_, 1);
    Rng rng(seed);
    for (int y = 0; y < height_; ++y) {
      for (int x = 0; x < width_; ++x) {
        double v = grey_[static_cast<size_t>(y) * width_ + x];
        if (noise_sigma > 0) v += noise_sigma * StandardNormal(rng);
        img.at(x, y) = static_cast<std::uint8_t>(std::clamp(std::lround(v), 0l, 255l));
      }
    }
    return img;
  }

 private:
  int width_, height_;
  std::vector<double> grey_;
};

inline Vec2 UnitAt(double angle_rad) { return {std::cos(angle_rad), std::sin(angle_rad)}; }

}  // namespace verge::test
