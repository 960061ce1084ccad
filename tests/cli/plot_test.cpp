#include "plot.hpp"

#include <opencv2/imgcodecs.hpp>

#include "support/test_support.hpp"
#include "verge/common/error.hpp"

namespace verge::cli {
namespace {

TEST(NiceTicks, StepsOfOneTwoFive) {
  const std::vector<double> u = NiceTicks(0, 1, 5);
  ASSERT_EQ(u.size(), 6u);
  for (size_t i = 0; i < u.size(); ++i) EXPECT_NEAR(u[i], 0.2 * i, 1e-12);
  // (4 - 0.7) / 6 = 0.55 rounds up to a step of 1: ticks 1, 2, 3, 4.
  const std::vector<double> t = NiceTicks(0.7, 4.0, 6);
  ASSERT_EQ(t.size(), 4u);
  EXPECT_DOUBLE_EQ(t[1] - t[0], 1.0);
  EXPECT_GE(t.front(), 0.7);
  EXPECT_LE(t.back(), 4.0);
  EXPECT_TRUE(NiceTicks(1, 1).empty());
}

TEST(WritePlotPng, DrawsTheSeriesInTheirColours) {
  Plot p;
  p.title = "error vs distance";
  p.xlabel = "distance (m)";
  p.ylabel = "error (mm)";
  PlotSeries a;
  a.name = "red line";
  a.x = {1, 2, 3};
  a.y = {1, 4, 9};
  a.color = {0, 0, 255};
  a.style = PlotSeries::Style::kLine;
  PlotSeries b;
  b.name = "green points";
  b.x = {1, 2, 3};
  b.y = {2, 3, 5};
  b.y_error = {0.5, 0.5, 0.5};
  b.color = {0, 200, 0};
  b.style = PlotSeries::Style::kPoints;
  p.series = {a, b};
  const std::string path = verge::test::MakeTempDir("plot") + "/p.png";
  WritePlotPng(p, path);
  const cv::Mat img = cv::imread(path);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, p.width);
  EXPECT_EQ(img.rows, p.height);
  int red = 0, green = 0;
  for (int y = 0; y < img.rows; ++y) {
    for (int x = 0; x < img.cols; ++x) {
      const cv::Vec3b c = img.at<cv::Vec3b>(y, x);
      if (c[2] > 200 && c[1] < 60 && c[0] < 60) ++red;
      if (c[1] > 150 && c[2] < 60 && c[0] < 60) ++green;
    }
  }
  // A 2 px line across most of the plot and three filled dots plus error bars.
  EXPECT_GT(red, 500);
  EXPECT_GT(green, 60);
}

TEST(WritePlotPng, RejectsEmptyOrMismatchedData) {
  Plot p;
  const std::string path = verge::test::MakeTempDir("plot_bad") + "/p.png";
  EXPECT_THROW(WritePlotPng(p, path), Error);
  PlotSeries s;
  s.x = {1, 2};
  s.y = {1};
  p.series = {s};
  EXPECT_THROW(WritePlotPng(p, path), Error);
  p.series[0].y = {1, 2};
  p.log_y = true;
  p.series[0].y = {-1, 0};  // nothing usable on a log axis
  EXPECT_THROW(WritePlotPng(p, path), Error);
}

}  // namespace
}  // namespace verge::cli
