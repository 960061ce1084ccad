#include "plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "verge/common/error.hpp"

namespace verge::cli {

namespace {

const std::array<std::array<int, 3>, 8> kPalette = {{{180, 119, 31},
                                                     {14, 127, 255},
                                                     {44, 160, 44},
                                                     {40, 39, 214},
                                                     {189, 103, 148},
                                                     {75, 86, 140},
                                                     {194, 119, 227},
                                                     {127, 127, 127}}};

}  // namespace

std::array<int, 3> PaletteColor(size_t k) { return kPalette[k % kPalette.size()]; }

namespace {

std::string TickLabel(double v, double step) {
  char buf[32];
  if (v == 0) return "0";
  const double a = std::abs(v);
  if (a >= 1e5 || a < 1e-3) {
    std::snprintf(buf, sizeof(buf), "%.0e", v);
  } else {
    const int decimals = std::max(0, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
    std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  }
  return buf;
}

}  // namespace

std::vector<double> NiceTicks(double lo, double hi, int target) {
  std::vector<double> ticks;
  if (!(hi > lo) || target < 1) return ticks;
  const double raw = (hi - lo) / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    step = m * mag;
    if (step >= raw) break;
  }
  for (double t = std::ceil(lo / step - 1e-9) * step; t <= hi + 1e-9 * step; t += step) {
    ticks.push_back(std::abs(t) < 1e-12 * step ? 0.0 : t);
  }
  return ticks;
}

namespace {

// The plot's data range and the axes' pixel rectangle: data (x, y) to image pixels.
struct PlotFrame {
  bool log_y = false;
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;  // data range (y0, y1 in log10 when log_y)
  int left = 90, right = 25, top = 45, bottom = 65;
  int pw = 0, ph = 0;  // axes width and height, pixels
  double ty(double y) const { return log_y ? std::log10(y) : y; }
  double px(double x) const { return left + (x - x0) / (x1 - x0) * pw; }
  double py(double y) const { return top + ph - (ty(y) - y0) / (y1 - y0) * ph; }
  cv::Point2d pt(double x, double y) const { return cv::Point2d(px(x), py(y)); }
  bool usable(double x, double y) const {
    return std::isfinite(x) && std::isfinite(y) && (!log_y || y > 0);
  }
};

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
const cv::Scalar kBlack(0, 0, 0);

// The data range of the usable points (with their error bars), the plot's fixed ranges,
// zero and padding applied; throws naming `path` on mismatched series or no finite data.
PlotFrame FramePlot(const Plot& plot, const std::string& path) {
  PlotFrame f;
  f.log_y = plot.log_y;
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const PlotSeries& s : plot.series) {
    VERGE_THROW_IF(s.x.size() != s.y.size(), path << ": series '" << s.name << "' has "
                                                  << s.x.size() << " x and " << s.y.size()
                                                  << " y values");
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!f.usable(s.x[i], s.y[i])) continue;
      x0 = std::min(x0, s.x[i]), x1 = std::max(x1, s.x[i]);
      const double e = i < s.y_error.size() && std::isfinite(s.y_error[i]) ? s.y_error[i] : 0;
      const double lo = plot.log_y ? s.y[i] : s.y[i] - e;
      y0 = std::min(y0, f.ty(lo)), y1 = std::max(y1, f.ty(s.y[i] + e));
    }
  }
  VERGE_THROW_IF(!std::isfinite(x0),
                 path << ": the plot '" << plot.title << "' has no finite data");
  if (plot.x_max > plot.x_min) x0 = plot.x_min, x1 = plot.x_max;
  if (plot.y_max > plot.y_min) y0 = f.ty(plot.y_min), y1 = f.ty(plot.y_max);
  if (plot.y_from_zero && !plot.log_y) y0 = std::min(y0, 0.0), y1 = std::max(y1, 0.0);
  if (x1 - x0 < 1e-12) x0 -= 0.5, x1 += 0.5;
  if (y1 - y0 < 1e-12) y0 -= 0.5, y1 += 0.5;
  if (!(plot.y_max > plot.y_min)) {
    const double pad = 0.05 * (y1 - y0);
    y1 += pad;
    if (!(plot.y_from_zero && y0 == 0.0)) y0 -= pad;
  }
  f.x0 = x0, f.x1 = x1, f.y0 = y0, f.y1 = y1;
  f.pw = plot.width - f.left - f.right;
  f.ph = plot.height - f.top - f.bottom;
  return f;
}

// Grid lines, ticks and tick labels of both axes, and the axes' box.
void DrawAxes(const Plot& plot, const PlotFrame& f, cv::Mat* img) {
  const cv::Scalar grid(225, 225, 225);
  const int left = f.left, top = f.top, pw = f.pw, ph = f.ph;
  const std::vector<double> xt = NiceTicks(f.x0, f.x1, 8);
  for (double t : xt) {
    const int X = static_cast<int>(std::lround(f.px(t)));
    cv::line(*img, {X, top}, {X, top + ph}, grid, 1);
    cv::line(*img, {X, top + ph}, {X, top + ph + 5}, kBlack, 1);
    const std::string label = TickLabel(t, xt.size() > 1 ? xt[1] - xt[0] : 1);
    int base = 0;
    const cv::Size sz = cv::getTextSize(label, kFont, 0.45, 1, &base);
    cv::putText(*img, label, {X - sz.width / 2, top + ph + 22}, kFont, 0.45, kBlack, 1,
                cv::LINE_AA);
  }
  std::vector<double> yt;
  if (plot.log_y) {
    for (double e = std::floor(f.y0); e <= std::ceil(f.y1); e += 1) {
      for (double m : {1.0, 2.0, 5.0}) {
        const double v = std::log10(m) + e;
        if (v >= f.y0 && v <= f.y1) yt.push_back(std::pow(10.0, v));
      }
    }
  } else {
    yt = NiceTicks(f.y0, f.y1, 7);
  }
  for (double t : yt) {
    const int Y = static_cast<int>(std::lround(f.py(t)));
    cv::line(*img, {left, Y}, {left + pw, Y}, grid, 1);
    cv::line(*img, {left - 5, Y}, {left, Y}, kBlack, 1);
    const double step = plot.log_y ? t : (yt.size() > 1 ? yt[1] - yt[0] : 1);
    const std::string label = TickLabel(t, step);
    int base = 0;
    const cv::Size sz = cv::getTextSize(label, kFont, 0.45, 1, &base);
    cv::putText(*img, label, {left - 9 - sz.width, Y + 5}, kFont, 0.45, kBlack, 1, cv::LINE_AA);
  }
  cv::rectangle(*img, {left, top}, {left + pw, top + ph}, kBlack, 1);
}

// The title, the x label and the vertical y label.
void DrawLabels(const Plot& plot, const PlotFrame& f, cv::Mat* img) {
  int base = 0;
  cv::Size sz = cv::getTextSize(plot.title, kFont, 0.6, 1, &base);
  cv::putText(*img, plot.title, {(plot.width - sz.width) / 2, 28}, kFont, 0.6, kBlack, 1,
              cv::LINE_AA);
  sz = cv::getTextSize(plot.xlabel, kFont, 0.5, 1, &base);
  cv::putText(*img, plot.xlabel, {f.left + (f.pw - sz.width) / 2, plot.height - 18}, kFont, 0.5,
              kBlack, 1, cv::LINE_AA);
  // Vertical y label: draw on a strip and rotate.
  sz = cv::getTextSize(plot.ylabel, kFont, 0.5, 1, &base);
  cv::Mat strip(sz.height + base + 6, sz.width + 6, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(strip, plot.ylabel, {3, sz.height + 2}, kFont, 0.5, kBlack, 1, cv::LINE_AA);
  cv::Mat rotated;
  cv::rotate(strip, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
  const int ry = std::max(0, f.top + (f.ph - rotated.rows) / 2);
  if (ry + rotated.rows <= img->rows && rotated.cols + 8 <= f.left) {
    rotated.copyTo((*img)(cv::Rect(8, ry, rotated.cols, rotated.rows)));
  }
}

using Legend = std::vector<std::pair<const PlotSeries*, cv::Scalar>>;

// One series (lines, dashes, points, error bars) on `area`, the axes' sub-image.
void DrawSeries(const Plot& plot, const PlotFrame& f, const PlotSeries& s, const cv::Scalar& colour,
                cv::Mat* area) {
  const cv::Point2d shift(-f.left, -f.top);
  const bool lines = s.style != PlotSeries::Style::kPoints;
  const bool points =
      s.style == PlotSeries::Style::kPoints || s.style == PlotSeries::Style::kLinePoints;
  cv::Point2d prev;
  bool have_prev = false;
  for (size_t i = 0; i < s.x.size(); ++i) {
    if (!f.usable(s.x[i], s.y[i])) {
      have_prev = false;
      continue;
    }
    const cv::Point2d p = f.pt(s.x[i], s.y[i]) + shift;
    if (lines && have_prev) {
      if (s.style == PlotSeries::Style::kDashed) {
        const double len = cv::norm(p - prev);
        const int n = std::max(1, static_cast<int>(len / 8));
        for (int k = 0; k < n; k += 2) {
          cv::line(*area, prev + (p - prev) * (double(k) / n),
                   prev + (p - prev) * (double(std::min(k + 1, n)) / n), colour, s.thickness,
                   cv::LINE_AA);
        }
      } else {
        cv::line(*area, prev, p, colour, s.thickness, cv::LINE_AA);
      }
    }
    if (points) cv::circle(*area, p, 3 + s.thickness / 2, colour, cv::FILLED, cv::LINE_AA);
    if (i < s.y_error.size() && std::isfinite(s.y_error[i]) && s.y_error[i] > 0) {
      const double lo =
          plot.log_y ? std::max(s.y[i] - s.y_error[i], s.y[i] * 0.1) : s.y[i] - s.y_error[i];
      const cv::Point2d a = f.pt(s.x[i], lo) + shift,
                        b = f.pt(s.x[i], s.y[i] + s.y_error[i]) + shift;
      cv::line(*area, a, b, colour, 1, cv::LINE_AA);
      cv::line(*area, a + cv::Point2d(-4, 0), a + cv::Point2d(4, 0), colour, 1, cv::LINE_AA);
      cv::line(*area, b + cv::Point2d(-4, 0), b + cv::Point2d(4, 0), colour, 1, cv::LINE_AA);
    }
    prev = p;
    have_prev = true;
  }
}

// Every series, clipped to the axes, in the palette's colours unless a series has its own;
// returns the named ones for the legend.
Legend DrawAllSeries(const Plot& plot, const PlotFrame& f, cv::Mat* img) {
  cv::Mat area = (*img)(cv::Rect(f.left, f.top, f.pw + 1, f.ph + 1));
  int palette = 0;
  Legend legend;
  for (const PlotSeries& s : plot.series) {
    std::array<int, 3> c = s.color;
    if (c[0] < 0 && c[1] < 0 && c[2] < 0) c = kPalette[palette++ % kPalette.size()];
    const cv::Scalar colour(c[0], c[1], c[2]);
    DrawSeries(plot, f, s, colour, &area);
    if (!s.name.empty()) legend.emplace_back(&s, colour);
  }
  return legend;
}

// The legend, top-left inside the axes.
void DrawLegend(const Legend& legend, const PlotFrame& f, cv::Mat* img) {
  if (legend.empty()) return;
  int wmax = 0, base = 0;
  for (const auto& [s, colour] : legend) {
    wmax = std::max(wmax, cv::getTextSize(s->name, kFont, 0.45, 1, &base).width);
  }
  const int lx = f.left + 10, ly = f.top + 10, row = 20;
  cv::rectangle(*img, {lx, ly}, {lx + wmax + 50, ly + row * static_cast<int>(legend.size()) + 6},
                cv::Scalar(255, 255, 255), cv::FILLED);
  cv::rectangle(*img, {lx, ly}, {lx + wmax + 50, ly + row * static_cast<int>(legend.size()) + 6},
                cv::Scalar(160, 160, 160), 1);
  for (size_t i = 0; i < legend.size(); ++i) {
    const int y = ly + 14 + row * static_cast<int>(i);
    const PlotSeries& s = *legend[i].first;
    if (s.style == PlotSeries::Style::kDashed) {
      cv::line(*img, {lx + 6, y - 4}, {lx + 14, y - 4}, legend[i].second, s.thickness);
      cv::line(*img, {lx + 22, y - 4}, {lx + 30, y - 4}, legend[i].second, s.thickness);
    } else if (s.style != PlotSeries::Style::kPoints) {
      cv::line(*img, {lx + 6, y - 4}, {lx + 32, y - 4}, legend[i].second, s.thickness, cv::LINE_AA);
    }
    if (s.style == PlotSeries::Style::kPoints || s.style == PlotSeries::Style::kLinePoints) {
      cv::circle(*img, {lx + 19, y - 4}, 4, legend[i].second, cv::FILLED, cv::LINE_AA);
    }
    cv::putText(*img, s.name, {lx + 40, y}, kFont, 0.45, kBlack, 1, cv::LINE_AA);
  }
}

}  // namespace

void WritePlotPng(const Plot& plot, const std::string& path) {
  VERGE_THROW_IF(plot.width < 200 || plot.height < 150 || plot.width > 8000 || plot.height > 8000,
                 path << ": plot size " << plot.width << "x" << plot.height
                      << " is outside 200x150..8000x8000");
  const PlotFrame frame = FramePlot(plot, path);
  cv::Mat img(plot.height, plot.width, CV_8UC3, cv::Scalar(255, 255, 255));
  DrawAxes(plot, frame, &img);
  DrawLabels(plot, frame, &img);
  DrawLegend(DrawAllSeries(plot, frame, &img), frame, &img);
  bool ok = false;
  try {
    ok = cv::imwrite(path, img);
  } catch (const cv::Exception& e) {
    throw Error(path, std::string("cannot write the plot: ") + e.what());
  }
  VERGE_THROW_IF(!ok, path << ": cannot write the plot");
}

}  // namespace verge::cli
