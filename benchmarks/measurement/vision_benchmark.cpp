// Vision benchmarks: SUSAN against cv::Canny and our normalised Hough against
// cv::HoughLines on the same frames (a 640x480 synthetic structure of many lines, and a
// 97x97 junction window), and the junction tracker on the two windows of one verging
// iteration. Run: build/benchmarks/measurement_vision_benchmarks
// (BM_SusanOverCannyFullFrame: SUSAN / Canny CPU-time ratio, both measured in each iteration)
#include <benchmark/benchmark.h>

#include <ctime>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "verge/measurement/hough.hpp"
#include "verge/measurement/junction_tracker.hpp"
#include "verge/measurement/susan.hpp"
#include "vision_test_images.hpp"

namespace verge::measurement {
namespace {

// A frame with ~40 lines: 12 random convex quadrilaterals on a gradient-free background,
// grey noise sigma 2 (deterministic).
struct Frames {
  Image frame;
  PixelRect window;   // 97x97 around a corner of one quadrilateral
  Image left, right;  // two rendered junction windows (an L and a T), 160x160
  Vec2 left_px, right_px;
  std::vector<Vec2> left_dirs, right_dirs;
};

const Frames& GetFrames() {
  static const Frames f = [] {
    Frames fr;
    test::SupersampledCanvas c(640, 480, 90);
    Rng rng(17);
    Vec2 corner(0, 0);
    for (int i = 0; i < 12; ++i) {
      const Vec2 centre(Uniform(rng, 80, 560), Uniform(rng, 70, 410));
      const double r = Uniform(rng, 40, 90);
      const double a0 = Uniform(rng, 0, 2 * M_PI);
      std::vector<Vec2> quad;
      for (int k = 0; k < 4; ++k) {
        const double a = a0 + k * M_PI / 2 + Uniform(rng, -0.3, 0.3);
        quad.push_back(centre + r * test::UnitAt(a));
      }
      c.FillPolygon(quad, i % 2 ? 170 : 30);
      if (i == 11) corner = quad[0];
    }
    fr.frame = c.Render(2.0, 3);
    fr.window = PixelRect::Around(corner, 48).Intersect(PixelRect::Full(fr.frame));
    test::SupersampledCanvas l(160, 160, 60);
    fr.left_px = Vec2(80.37, 79.81);
    fr.left_dirs = {test::UnitAt(0.2), test::UnitAt(1.75)};
    l.FillWedge(fr.left_px, fr.left_dirs[0], fr.left_dirs[1], 190);
    fr.left = l.Render(2.0, 5);
    test::SupersampledCanvas r(160, 160, 50);
    fr.right_px = Vec2(80.55, 80.29);
    const Vec2 t = test::UnitAt(0.14), s = test::UnitAt(1.3);
    r.AddHalfPlane(fr.right_px, Vec2(-t.y(), t.x()), 70);
    r.AddWedge(fr.right_px, t, s, 80);
    fr.right = r.Render(2.0, 6);
    fr.right_dirs = {t, -t, s};
    return fr;
  }();
  return f;
}

cv::Mat Wrap(const Image& img) {
  return cv::Mat(img.height, img.width, CV_8UC1, const_cast<std::uint8_t*>(img.pixels.data()));
}
cv::Rect ToCv(const PixelRect& r) { return {r.x, r.y, r.width, r.height}; }

void BM_SusanFullFrame(benchmark::State& state) {
  const Frames& f = GetFrames();
  SusanDetector susan;
  size_t n = 0;
  for (auto _ : state) {
    const auto edges = susan.Detect(f.frame);
    n = edges.size();
    benchmark::DoNotOptimize(edges.data());
  }
  state.counters["edges"] = static_cast<double>(n);
}
BENCHMARK(BM_SusanFullFrame)->Unit(benchmark::kMicrosecond);

void BM_CvCannyFullFrame(benchmark::State& state) {
  const cv::Mat m = Wrap(GetFrames().frame);
  cv::Mat edges;
  for (auto _ : state) {
    cv::Canny(m, edges, 40, 100);
    benchmark::DoNotOptimize(edges.data);
  }
  state.counters["edges"] = cv::countNonZero(edges);
}
BENCHMARK(BM_CvCannyFullFrame)->Unit(benchmark::kMicrosecond);

// SUSAN and cv::Canny on the same frame, alternating within each iteration, each timed by
// the thread's CPU clock (both single-threaded): the ratio of their sums is the cost ratio
// under the same machine load, which the separate benchmarks above only share on average.
double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

void BM_SusanOverCannyFullFrame(benchmark::State& state) {
  const Frames& f = GetFrames();
  const cv::Mat m = Wrap(f.frame);
  SusanDetector susan;
  cv::Mat canny;
  double susan_s = 0, canny_s = 0;
  for (auto _ : state) {
    const double t0 = ThreadCpuSeconds();
    const auto edges = susan.Detect(f.frame);
    const double t1 = ThreadCpuSeconds();
    cv::Canny(m, canny, 40, 100);
    const double t2 = ThreadCpuSeconds();
    benchmark::DoNotOptimize(edges.data());
    benchmark::DoNotOptimize(canny.data);
    susan_s += t1 - t0;
    canny_s += t2 - t1;
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["susan_us"] = 1e6 * susan_s / n;
  state.counters["canny_us"] = 1e6 * canny_s / n;
  state.counters["ratio"] = susan_s / canny_s;
}
BENCHMARK(BM_SusanOverCannyFullFrame)->Unit(benchmark::kMicrosecond);

void BM_SusanWindow(benchmark::State& state) {
  const Frames& f = GetFrames();
  SusanDetector susan;
  size_t n = 0;
  for (auto _ : state) {
    const auto edges = susan.Detect(f.frame, f.window);
    n = edges.size();
    benchmark::DoNotOptimize(edges.data());
  }
  state.counters["edges"] = static_cast<double>(n);
}
BENCHMARK(BM_SusanWindow)->Unit(benchmark::kMicrosecond);

void BM_CvCannyWindow(benchmark::State& state) {
  const Frames& f = GetFrames();
  const cv::Mat m = Wrap(f.frame)(ToCv(f.window));
  cv::Mat edges;
  for (auto _ : state) {
    cv::Canny(m, edges, 40, 100);
    benchmark::DoNotOptimize(edges.data);
  }
  state.counters["edges"] = cv::countNonZero(edges);
}
BENCHMARK(BM_CvCannyWindow)->Unit(benchmark::kMicrosecond);

// Hough on the same edges: ours on SUSAN edge pixels (votes near each normal, normalised,
// NMS, TLS refinement); cv::HoughLines on the Canny map (full sinusoids, same resolution:
// 1 px, 0.5 deg), threshold near our min_votes scaled to the region.
void BM_HoughFullFrame(benchmark::State& state) {
  const Frames& f = GetFrames();
  const auto edges = DetectSusanEdges(f.frame);
  const PixelRect roi = PixelRect::Full(f.frame);
  size_t n = 0;
  for (auto _ : state) {
    const auto lines = DetectLines(edges, roi, 48);
    n = lines.size();
    benchmark::DoNotOptimize(lines.data());
  }
  state.counters["lines"] = static_cast<double>(n);
}
BENCHMARK(BM_HoughFullFrame)->Unit(benchmark::kMicrosecond);

void BM_CvHoughLinesFullFrame(benchmark::State& state) {
  cv::Mat edges;
  cv::Canny(Wrap(GetFrames().frame), edges, 40, 100);
  std::vector<cv::Vec2f> lines;
  for (auto _ : state) {
    cv::HoughLines(edges, lines, 1.0, CV_PI / 360, 40);
    benchmark::DoNotOptimize(lines.data());
  }
  state.counters["lines"] = static_cast<double>(lines.size());
}
BENCHMARK(BM_CvHoughLinesFullFrame)->Unit(benchmark::kMicrosecond);

void BM_HoughWindow(benchmark::State& state) {
  const Frames& f = GetFrames();
  const auto edges = DetectSusanEdges(f.frame, f.window);
  size_t n = 0;
  for (auto _ : state) {
    const auto lines = DetectLines(edges, f.window, 4);
    n = lines.size();
    benchmark::DoNotOptimize(lines.data());
  }
  state.counters["lines"] = static_cast<double>(n);
}
BENCHMARK(BM_HoughWindow)->Unit(benchmark::kMicrosecond);

void BM_CvHoughLinesWindow(benchmark::State& state) {
  const Frames& f = GetFrames();
  cv::Mat edges;
  cv::Canny(Wrap(f.frame)(ToCv(f.window)), edges, 40, 100);
  std::vector<cv::Vec2f> lines;
  for (auto _ : state) {
    cv::HoughLines(edges, lines, 1.0, CV_PI / 360, 20);
    benchmark::DoNotOptimize(lines.data());
  }
  state.counters["lines"] = static_cast<double>(lines.size());
}
BENCHMARK(BM_CvHoughLinesWindow)->Unit(benchmark::kMicrosecond);

// One verging iteration's vision: the tracker on the left and the right window (97x97).
void BM_TrackerWindowPair(benchmark::State& state) {
  const Frames& f = GetFrames();
  const Vec2 offset(3.2, -2.6);
  int found = 0;
  for (auto _ : state) {
    const JunctionDetection l = DetectJunction(f.left, f.left_px + offset, f.left_dirs, 2);
    const JunctionDetection r = DetectJunction(f.right, f.right_px + offset, f.right_dirs, 2);
    found = l.found() + r.found();
    benchmark::DoNotOptimize(l.pixel.data());
    benchmark::DoNotOptimize(r.pixel.data());
  }
  state.counters["found"] = found;
}
BENCHMARK(BM_TrackerWindowPair)->Unit(benchmark::kMicrosecond);

// The same with OpenCV's peers in place of ours (Canny + HoughLines, intersection of the
// two strongest non-parallel lines): the cost of a library-only pipeline, for the ratio.
void BM_CvPipelineWindowPair(benchmark::State& state) {
  const Frames& f = GetFrames();
  const Vec2 offset(3.2, -2.6);
  auto run = [&](const Image& img, const Vec2& px) {
    const PixelRect w = PixelRect::Around(px + offset, 48).Intersect(PixelRect::Full(img));
    cv::Mat edges;
    cv::Canny(Wrap(img)(ToCv(w)), edges, 40, 100);
    std::vector<cv::Vec2f> lines;
    cv::HoughLines(edges, lines, 1.0, CV_PI / 360, 20);
    return lines.size();
  };
  size_t n = 0;
  for (auto _ : state) {
    n = run(f.left, f.left_px) + run(f.right, f.right_px);
    benchmark::DoNotOptimize(n);
  }
  state.counters["lines"] = static_cast<double>(n);
}
BENCHMARK(BM_CvPipelineWindowPair)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace verge::measurement

// OpenCV single-threaded so that CPU time compares like with like (Google Benchmark counts
// the main thread's CPU time only).
int main(int argc, char** argv) {
  cv::setNumThreads(1);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
