// SUSAN edge detector (Smith & Brady, "SUSAN - a new approach to low level image
// processing", IJCV 23(1), 1997), written here because OpenCV has none. The paper's
// junction tracker (section III) runs it on a window around the predicted junction and
// feeds the edge pixels to the normalised Hough transform (hough.hpp).
//
// Pixels: origin at the centre of the top-left pixel, x right, y down (OpenCV convention,
// as verge::CameraIntrinsics). Grey levels are 8-bit.
//
// Thread safety: the functions are pure; a SusanDetector may be used from one thread at a
// time (it keeps scratch buffers), distinct detectors from several threads.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "verge/common/geometry.hpp"
#include "verge/common/image.hpp"

namespace verge::measurement {

// A rectangle of pixels [x, x + width) x [y, y + height) in image coordinates.
struct PixelRect {
  int x = 0;
  int y = 0;
  int width = 0;
  int height = 0;
  bool empty() const { return width <= 0 || height <= 0; }
  bool Contains(const Vec2& p) const {
    return p.x() >= x - 0.5 && p.y() >= y - 0.5 && p.x() <= x + width - 0.5 &&
           p.y() <= y + height - 0.5;
  }
  // Intersection with another rectangle (empty when they do not overlap).
  PixelRect Intersect(const PixelRect& o) const;
  // The square [c - half, c + half] around the pixel nearest to `center`.
  static PixelRect Around(const Vec2& center, int half_size);
  static PixelRect Full(const Image& image) { return {0, 0, image.width, image.height}; }
};

// How the edge normal of each edge pixel is found.
enum class SusanDirection {
  // Smith & Brady: from the nucleus-to-USAN-centroid vector when the centroid is far from
  // the nucleus ("inter-pixel" edge), else from the USAN's second moments ("intra-pixel").
  kUsanMoments,
  // The first moment of the grey levels over the same 37-pixel mask with Gaussian weights,
  // sum w(r) (I(r0 + r) - I(r0)) r, w = exp(-|r|^2 / (2 sigma^2)): a derivative-of-Gaussian
  // gradient restricted to the mask. Linear in the grey levels, hence free of the
  // quantisation of the nearly binary similarity c: on anti-aliased steps at any angle the
  // normal is within 0.9 deg, against 13 deg for kUsanMoments (docs/vision.md). Default.
  kGreyMoment,
};

// How the sub-pixel position along the normal is found.
enum class SusanSubpixel {
  kNone,         // the pixel centre
  kParabola,     // vertex of the parabola through R at -1, 0, +1 along the normal
  kGreyBalance,  // parabola, then the grey-level balance point along the normal (below)
};

struct SusanOptions {
  // Brightness threshold t (grey levels): pixels within ~t of the nucleus are "similar".
  // Smith & Brady use 20-27 for 8-bit images; lower finds fainter edges and more noise.
  double brightness_threshold = 20.0;
  // Geometric threshold as a fraction of n_max = 37 (Smith & Brady: 3/4 for edges).
  double geometric_fraction = 0.75;
  // Edge pixels whose response R = g - n is below this (in mask pixels, 0..g) are dropped.
  double min_response = 1.0;
  // Non-maximum suppression of R along the edge normal.
  bool non_maximum_suppression = true;
  SusanDirection direction = SusanDirection::kGreyMoment;
  // Gaussian weight sigma (px) of kGreyMoment; 1.2 minimises the angle error on the 37 mask.
  double moment_sigma_px = 1.2;
  SusanSubpixel subpixel = SusanSubpixel::kGreyBalance;
  // Half length (px) of the grey-level profile used by kGreyBalance.
  int balance_half_length_px = 3;
  // Throws verge::Error naming the option when a value is out of range.
  void Validate() const;
};

struct EdgePixel {
  Vec2 position = Vec2::Zero();  // sub-pixel position, image pixels
  Vec2 normal = Vec2::UnitX();   // unit normal, pointing from dark to bright
  double strength = 0.0;         // SUSAN response R = g - n (mask pixels)
  int x = 0;                     // integer pixel of the nucleus
  int y = 0;
  // Unit edge direction (tangent), normal rotated by +90 deg.
  Vec2 direction() const { return {-normal.y(), normal.x()}; }
};

struct SusanSummary {
  PixelRect roi;       // the rectangle searched (clipped to the image minus the mask)
  int candidates = 0;  // pixels with R > 0 before non-maximum suppression
  int edges = 0;       // edge pixels returned
  std::string BriefReport() const;
};

// The 37-pixel circular mask (radius 3.4): offsets (dx, dy).
const std::array<std::array<int, 2>, 37>& SusanMask();

// Robust estimate of the image noise sigma (grey levels) inside `roi` (the full image when
// empty): the median absolute response of Immerkaer's Laplacian-difference mask
// [1 -2 1; -2 4 -2; 1 -2 1] (whose response to white noise has sigma 6 sigma_n), divided
// by 0.6745 * 6. The median makes it insensitive to the edges and corners that cover less
// than half of the region, and the mask cancels linear shading. Returns 0 for a region
// smaller than 3x3 or an empty image. Throws verge::Error on a colour image.
double EstimateNoiseSigma(const Image& image, const PixelRect& roi = {});

class SusanDetector {
 public:
  explicit SusanDetector(const SusanOptions& options = {});
  ~SusanDetector();
  SusanDetector(SusanDetector&&) noexcept;
  SusanDetector& operator=(SusanDetector&&) noexcept;

  const SusanOptions& options() const;

  // Edge pixels of a grey image (channels == 1; a colour image is an error) inside `roi`
  // (the full image when roi is empty). The mask reads pixels up to 3 px outside the ROI
  // when they are in the image; pixels closer than 3 px (4 with NMS) to the image border
  // are never edges. Throws verge::Error on an empty or colour image.
  std::vector<EdgePixel> Detect(const Image& image, const PixelRect& roi = {},
                                SusanSummary* summary = nullptr);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Convenience: one-shot detection.
std::vector<EdgePixel> DetectSusanEdges(const Image& image, const PixelRect& roi = {},
                                        const SusanOptions& options = {},
                                        SusanSummary* summary = nullptr);

// The raw USAN area n (in mask pixels, 0..37) at pixel (x, y), for tests and figures.
// Precondition: 3 <= x < width - 3, 3 <= y < height - 3.
double SusanUsanArea(const Image& image, int x, int y, double brightness_threshold);

}  // namespace verge::measurement
