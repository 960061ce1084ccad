// Internal to verge::measurement: conversions between verge's camera types and OpenCV's
// matrices (K 3x3 CV_64F, distortion 1x5 CV_64F in OpenCV's order k1, k2, p1, p2, k3).
#pragma once

#include <opencv2/core.hpp>

#include "verge/common/camera.hpp"

namespace verge::measurement::internal {

inline cv::Mat CameraMatrix(const CameraIntrinsics& c) {
  return (cv::Mat_<double>(3, 3) << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
}

inline cv::Mat DistortionVector(const CameraIntrinsics& c) {
  cv::Mat d(1, 5, CV_64F);
  for (int i = 0; i < 5; ++i) d.at<double>(0, i) = c.distortion[i];
  return d;
}

inline CameraIntrinsics FromCv(const cv::Mat& K, const cv::Mat& D, int width, int height) {
  CameraIntrinsics c;
  c.width = width;
  c.height = height;
  c.fx = K.at<double>(0, 0);
  c.fy = K.at<double>(1, 1);
  c.cx = K.at<double>(0, 2);
  c.cy = K.at<double>(1, 2);
  for (int i = 0; i < 5 && i < static_cast<int>(D.total()); ++i) c.distortion[i] = D.at<double>(i);
  return c;
}

}  // namespace verge::measurement::internal
