// SUSAN edge detector (Smith & Brady 1997). See susan.hpp for the contract.
#include "verge/measurement/susan.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "verge/common/error.hpp"

namespace verge::measurement {
namespace {

constexpr int kMaskRadius = 3;  // the mask reaches 3 px from the nucleus
constexpr int kMaskArea = 37;

// Rows of widths 3, 5, 7, 7, 7, 5, 3: the digital disc of radius 3.4.
std::array<std::array<int, 2>, 37> MakeMask() {
  std::array<std::array<int, 2>, 37> m{};
  int k = 0;
  for (int dy = -3; dy <= 3; ++dy) {
    const int half = (dy == -3 || dy == 3) ? 1 : (dy == -2 || dy == 2) ? 2 : 3;
    for (int dx = -half; dx <= half; ++dx) m[k++] = {dx, dy};
  }
  return m;
}

// Bilinear grey level at (x, y); the caller keeps (x, y) at least 1 px inside the image.
double Bilinear(const Image& img, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x));
  const int y0 = static_cast<int>(std::floor(y));
  const double fx = x - x0;
  const double fy = y - y0;
  const std::uint8_t* p = img.pixels.data() + static_cast<size_t>(y0) * img.width + x0;
  const double top = p[0] + fx * (p[1] - p[0]);
  const double bottom = p[img.width] + fx * (p[img.width + 1] - p[img.width]);
  return top + fy * (bottom - top);
}

}  // namespace

PixelRect PixelRect::Intersect(const PixelRect& o) const {
  const int x0 = std::max(x, o.x);
  const int y0 = std::max(y, o.y);
  const int x1 = std::min(x + width, o.x + o.width);
  const int y1 = std::min(y + height, o.y + o.height);
  if (x1 <= x0 || y1 <= y0) return {x0, y0, 0, 0};
  return {x0, y0, x1 - x0, y1 - y0};
}

double EstimateNoiseSigma(const Image& image, const PixelRect& roi_in) {
  if (image.empty()) return 0.0;
  VERGE_THROW_IF(image.channels != 1,
                 "EstimateNoiseSigma: needs a grey image, got " << image.channels << " channels");
  const PixelRect roi = (roi_in.empty() ? PixelRect::Full(image) : roi_in)
                            .Intersect({1, 1, image.width - 2, image.height - 2});
  if (roi.empty()) return 0.0;
  std::vector<int> response;
  response.reserve(static_cast<size_t>(roi.width) * roi.height);
  for (int y = roi.y; y < roi.y + roi.height; ++y) {
    for (int x = roi.x; x < roi.x + roi.width; ++x) {
      const int v = image.at(x - 1, y - 1) - 2 * image.at(x, y - 1) + image.at(x + 1, y - 1) -
                    2 * image.at(x - 1, y) + 4 * image.at(x, y) - 2 * image.at(x + 1, y) +
                    image.at(x - 1, y + 1) - 2 * image.at(x, y + 1) + image.at(x + 1, y + 1);
      response.push_back(std::abs(v));
    }
  }
  auto mid = response.begin() + static_cast<std::ptrdiff_t>(response.size() / 2);
  std::nth_element(response.begin(), mid, response.end());
  return *mid / (0.6745 * 6.0);
}

PixelRect PixelRect::Around(const Vec2& center, int half_size) {
  const int cx = static_cast<int>(std::lround(center.x()));
  const int cy = static_cast<int>(std::lround(center.y()));
  return {cx - half_size, cy - half_size, 2 * half_size + 1, 2 * half_size + 1};
}

void SusanOptions::Validate() const {
  VERGE_THROW_IF(!(brightness_threshold >= 1.0 && brightness_threshold <= 128.0),
                 "SusanOptions.brightness_threshold must be in [1, 128] grey levels, got "
                     << brightness_threshold);
  VERGE_THROW_IF(!(geometric_fraction > 0.0 && geometric_fraction <= 1.0),
                 "SusanOptions.geometric_fraction must be in (0, 1], got " << geometric_fraction);
  VERGE_THROW_IF(
      !(min_response >= 0.0 && min_response < geometric_fraction * kMaskArea),
      "SusanOptions.min_response must be in [0, g) with g = geometric_fraction * 37, got "
          << min_response);
  VERGE_THROW_IF(!(moment_sigma_px >= 0.3 && moment_sigma_px <= 10.0),
                 "SusanOptions.moment_sigma_px must be in [0.3, 10], got " << moment_sigma_px);
  VERGE_THROW_IF(
      balance_half_length_px < 1 || balance_half_length_px > 10,
      "SusanOptions.balance_half_length_px must be in [1, 10], got " << balance_half_length_px);
}

std::string SusanSummary::BriefReport() const {
  std::ostringstream os;
  os << "SUSAN: roi " << roi.width << "x" << roi.height << "+" << roi.x << "+" << roi.y << ", "
     << candidates << " candidates, " << edges << " edge pixels";
  return os.str();
}

const std::array<std::array<int, 2>, 37>& SusanMask() {
  static const std::array<std::array<int, 2>, 37> mask = MakeMask();
  return mask;
}

struct SusanDetector::Impl {
  SusanOptions options;
  float lut[511];                // c(d) = exp(-(d / t)^6), d = I - I0 in [-255, 255]
  std::vector<float> response;   // R over the expanded ROI
  cv::Mat local_min, local_max;  // 7x7 grey range, for the exact flat-pixel rejection
  int flat_range = 0;            // range <= this => every c >= g / 37 => n >= g, no edge
  std::vector<int> offsets;      // mask offsets for the current image width
  double moment_weight[37];      // Gaussian weights of the grey moment
  int offsets_width = -1;

  explicit Impl(const SusanOptions& o) : options(o) {
    options.Validate();
    const double sigma = options.moment_sigma_px;
    for (int k = 0; k < kMaskArea; ++k) {
      const auto& m = SusanMask()[k];
      const double r2 = m[0] * m[0] + m[1] * m[1];
      moment_weight[k] = std::exp(-r2 / (2 * sigma * sigma));
    }
    for (int d = -255; d <= 255; ++d) {
      lut[d + 255] = static_cast<float>(std::exp(-std::pow(d / options.brightness_threshold, 6)));
    }
    // Largest |d| with 37 c(d) >= g (with a float-rounding margin): a pixel whose 7x7 box
    // has a grey range within it has n >= g and cannot be an edge.
    const float g = static_cast<float>(options.geometric_fraction * kMaskArea);
    flat_range = -1;
    while (flat_range < 255 && kMaskArea * lut[flat_range + 1 + 255] >= g + 1e-3f) ++flat_range;
  }

  void PrepareOffsets(int width) {
    if (offsets_width == width) return;
    offsets.clear();
    for (const auto& m : SusanMask()) offsets.push_back(m[1] * width + m[0]);
    offsets_width = width;
  }
};

SusanDetector::SusanDetector(const SusanOptions& options)
    : impl_(std::make_unique<Impl>(options)) {}
SusanDetector::~SusanDetector() = default;
SusanDetector::SusanDetector(SusanDetector&&) noexcept = default;
SusanDetector& SusanDetector::operator=(SusanDetector&&) noexcept = default;
const SusanOptions& SusanDetector::options() const { return impl_->options; }

std::vector<EdgePixel> SusanDetector::Detect(const Image& image, const PixelRect& roi_in,
                                             SusanSummary* summary) {
  VERGE_THROW_IF(image.empty(), "SUSAN: empty image");
  VERGE_THROW_IF(image.channels != 1,
                 "SUSAN: needs a grey image (1 channel), got " << image.channels << " channels");
  VERGE_THROW_IF(image.pixels.size() != static_cast<size_t>(image.width) * image.height,
                 "SUSAN: image buffer size does not match width x height");
  Impl& im = *impl_;
  const SusanOptions& opt = im.options;
  const int W = image.width;
  const int H = image.height;
  // Pixels whose mask fits in the image.
  const PixelRect valid{kMaskRadius, kMaskRadius, W - 2 * kMaskRadius, H - 2 * kMaskRadius};
  const PixelRect roi = (roi_in.empty() ? PixelRect::Full(image) : roi_in).Intersect(valid);
  std::vector<EdgePixel> edges;
  if (summary) *summary = SusanSummary{roi, 0, 0};
  if (roi.empty()) return edges;

  // R over the ROI grown by one pixel (for non-maximum suppression at its border).
  const PixelRect big =
      PixelRect{roi.x - 1, roi.y - 1, roi.width + 2, roi.height + 2}.Intersect(valid);
  im.PrepareOffsets(W);
  const int* off = im.offsets.data();
  const float* lut = im.lut + 255;
  const float g = static_cast<float>(opt.geometric_fraction * kMaskArea);
  im.response.assign(static_cast<size_t>(big.width) * big.height, 0.0f);
  const std::uint8_t* base = image.pixels.data();
  // 7x7 min and max over `big` (the box reads 3 px around it, inside the image).
  {
    const cv::Mat full(H, W, CV_8UC1, const_cast<std::uint8_t*>(base));
    const cv::Rect outer(big.x - kMaskRadius, big.y - kMaskRadius, big.width + 2 * kMaskRadius,
                         big.height + 2 * kMaskRadius);
    const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(7, 7));
    cv::erode(full(outer), im.local_min, kernel, cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
    cv::dilate(full(outer), im.local_max, kernel, cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
  }
  const int flat_range = im.flat_range;
  for (int y = big.y; y < big.y + big.height; ++y) {
    float* rrow = im.response.data() + static_cast<size_t>(y - big.y) * big.width - big.x;
    const std::uint8_t* prow = base + static_cast<size_t>(y) * W;
    const std::uint8_t* lo =
        im.local_min.ptr<std::uint8_t>(y - big.y + kMaskRadius) + kMaskRadius - big.x;
    const std::uint8_t* hi =
        im.local_max.ptr<std::uint8_t>(y - big.y + kMaskRadius) + kMaskRadius - big.x;
    for (int x = big.x; x < big.x + big.width; ++x) {
      if (hi[x] - lo[x] <= flat_range) continue;
      const std::uint8_t* p = prow + x;
      const float* l = lut - p[0];
      float n = 0.0f;
      for (int k = 0; k < kMaskArea; ++k) n += l[p[off[k]]];
      if (n < g) rrow[x] = g - n;
    }
  }
  auto R = [&](int x, int y) -> float {
    if (x < big.x || y < big.y || x >= big.x + big.width || y >= big.y + big.height) return 0.0f;
    return im.response[static_cast<size_t>(y - big.y) * big.width + (x - big.x)];
  };

  const auto& mask = SusanMask();
  int candidates = 0;
  const int L = opt.balance_half_length_px;
  for (int y = roi.y; y < roi.y + roi.height; ++y) {
    for (int x = roi.x; x < roi.x + roi.width; ++x) {
      const float r0 = R(x, y);
      if (r0 <= 0.0f) continue;
      ++candidates;
      if (r0 < opt.min_response) continue;
      const std::uint8_t* p = base + static_cast<size_t>(y) * W + x;
      const int i0 = p[0];
      // Grey first moment (dark -> bright) and USAN moments.
      double gx = 0, gy = 0, cx = 0, cy = 0, n = 0, cxx = 0, cyy = 0, cxy = 0;
      for (int k = 0; k < kMaskArea; ++k) {
        const int dx = mask[k][0];
        const int dy = mask[k][1];
        const int d = p[off[k]] - i0;
        gx += d * im.moment_weight[k] * dx;
        gy += d * im.moment_weight[k] * dy;
        if (opt.direction == SusanDirection::kUsanMoments) {
          const double c = lut[d];
          n += c;
          cx += c * dx;
          cy += c * dy;
          cxx += c * dx * dx;
          cyy += c * dy * dy;
          cxy += c * dx * dy;
        }
      }
      Vec2 normal;
      if (opt.direction == SusanDirection::kGreyMoment) {
        normal = Vec2(gx, gy);
      } else {
        const Vec2 centroid(cx / n, cy / n);
        if (n > 2 * kMaskRadius && centroid.norm() > 1.0) {
          normal = -centroid;  // USAN lies on the nucleus' side; orient below
        } else {
          // Intra-pixel: the USAN is elongated along the edge; the normal is its minor axis.
          const double tangent = 0.5 * std::atan2(2.0 * cxy, cxx - cyy);
          normal = Vec2(-std::sin(tangent), std::cos(tangent));
        }
        if (normal.dot(Vec2(gx, gy)) < 0) normal = -normal;
      }
      const double nn = normal.norm();
      if (!(nn > 1e-9)) continue;
      normal /= nn;
      // Quantised step along the normal for NMS and the parabola.
      int sx = 0, sy = 0;
      {
        const double a = std::atan2(normal.y(), normal.x());
        const int q = static_cast<int>(std::lround(a / (M_PI / 4))) & 7;
        static const int kDx[8] = {1, 1, 0, -1, -1, -1, 0, 1};
        static const int kDy[8] = {0, 1, 1, 1, 0, -1, -1, -1};
        sx = kDx[q];
        sy = kDy[q];
      }
      const float rm = R(x - sx, y - sy);
      const float rp = R(x + sx, y + sy);
      if (opt.non_maximum_suppression && !(r0 > rm && r0 >= rp)) continue;
      Vec2 pos(x, y);
      if (opt.subpixel != SusanSubpixel::kNone) {
        const double den = rm - 2.0 * r0 + rp;
        double s = den < 0 ? 0.5 * (rm - rp) / den : 0.0;
        s = std::clamp(s, -0.5, 0.5);
        // Move along the quantised step, then keep only the part along the normal.
        const Vec2 step(sx, sy);
        pos += (s * step.dot(normal)) * normal;
      }
      if (opt.subpixel == SusanSubpixel::kGreyBalance) {
        // Grey-level balance along the normal: for a step (area-sampled, possibly blurred
        // symmetrically) at offset e from pos, samples f_k = (I_k - A) / (B - A),
        // k = -L..L, sum to L + 1/2 - e.
        const Vec2 a = pos - L * normal;
        const Vec2 b = pos + L * normal;
        if (a.minCoeff() >= 0 && b.minCoeff() >= 0 && a.x() < W - 1 && b.x() < W - 1 &&
            a.y() < H - 1 && b.y() < H - 1) {
          double prof[21];
          for (int k = -L; k <= L; ++k) {
            const Vec2 q = pos + k * normal;
            prof[k + L] = Bilinear(image, q.x(), q.y());
          }
          const double A = prof[0];
          const double B = prof[2 * L];
          if (B - A > 0.5 * opt.brightness_threshold) {
            double sum = 0;
            bool monotone = true;
            for (int k = 0; k <= 2 * L; ++k) {
              const double f = (prof[k] - A) / (B - A);
              if (f < -0.15 || f > 1.15) monotone = false;
              sum += std::clamp(f, 0.0, 1.0);
            }
            const double e = L + 0.5 - sum;
            if (monotone && std::abs(e) <= 1.0) pos += e * normal;
          }
        }
      }
      EdgePixel ep;
      ep.position = pos;
      ep.normal = normal;
      ep.strength = r0;
      ep.x = x;
      ep.y = y;
      edges.push_back(ep);
    }
  }
  if (summary) {
    summary->candidates = candidates;
    summary->edges = static_cast<int>(edges.size());
  }
  return edges;
}

std::vector<EdgePixel> DetectSusanEdges(const Image& image, const PixelRect& roi,
                                        const SusanOptions& options, SusanSummary* summary) {
  SusanDetector detector(options);
  return detector.Detect(image, roi, summary);
}

double SusanUsanArea(const Image& image, int x, int y, double brightness_threshold) {
  VERGE_CHECK(x >= kMaskRadius && y >= kMaskRadius && x < image.width - kMaskRadius &&
              y < image.height - kMaskRadius);
  const int i0 = image.at(x, y);
  double n = 0;
  for (const auto& m : SusanMask()) {
    const double d = image.at(x + m[0], y + m[1]) - i0;
    n += std::exp(-std::pow(d / brightness_threshold, 6));
  }
  return n;
}

}  // namespace verge::measurement
