#include "verge/measurement/photogrammetry.hpp"

#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "opencv_convert.hpp"
#include "verge/common/error.hpp"
#include "verge/common/lines.hpp"
#include "verge/measurement/fixation_fit.hpp"

namespace verge::measurement {

namespace {

using internal::CameraMatrix;
using internal::DistortionVector;
using internal::FromCv;

std::vector<std::vector<cv::Point2f>> ToCv(const std::vector<std::vector<Vec2>>& views) {
  std::vector<std::vector<cv::Point2f>> out;
  for (const auto& v : views) {
    std::vector<cv::Point2f> pts;
    for (const Vec2& p : v) pts.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
    out.push_back(std::move(pts));
  }
  return out;
}
std::vector<std::vector<cv::Point3f>> BoardCopies(const std::vector<Vec3>& board, size_t n) {
  std::vector<cv::Point3f> b;
  for (const Vec3& p : board) {
    b.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
  }
  return std::vector<std::vector<cv::Point3f>>(n, b);
}

// Covariance of f(pl, pr) (3-vector) from isotropic pixel noise by central differences.
template <typename F>
Mat3 PropagatePixelNoise(const F& f, const Vec2& pl, const Vec2& pr, double sigma_px) {
  Eigen::Matrix<double, 3, 4> J;
  const double h = 1e-3;  // px; f is smooth on this scale
  for (int i = 0; i < 4; ++i) {
    Vec2 a = pl, b = pr, c = pl, d = pr;
    if (i < 2) {
      a[i] += h, c[i] -= h;
    } else {
      b[i - 2] += h, d[i - 2] -= h;
    }
    J.col(i) = (f(a, b) - f(c, d)) / (2 * h);
  }
  return sigma_px * sigma_px * J * J.transpose();
}

PointObservation Invalid(const std::string& method) {
  PointObservation o;
  o.method = method;
  o.p_in_head.setConstant(std::numeric_limits<double>::quiet_NaN());
  o.covariance = Mat3::Identity() * std::numeric_limits<double>::infinity();
  return o;
}

}  // namespace

bool DetectCheckerboard(const Image& image, int rows, int cols, std::vector<Vec2>* corners) {
  VERGE_THROW_IF(rows < 2 || cols < 2, "DetectCheckerboard: the board needs >= 2x2 inner corners");
  if (image.empty() || image.channels != 1) return false;
  const cv::Mat img(image.height, image.width, CV_8UC1,
                    const_cast<std::uint8_t*>(image.pixels.data()));
  std::vector<cv::Point2f> pts;
  const bool found = cv::findChessboardCorners(
      img, cv::Size(cols, rows), pts, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
  if (!found) return false;
  cv::cornerSubPix(img, pts, cv::Size(5, 5), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-3));
  corners->clear();
  for (const cv::Point2f& p : pts) corners->emplace_back(p.x, p.y);
  return true;
}

CameraCalibrationResult CalibrateCamera(const std::vector<std::vector<Vec2>>& views,
                                        const std::vector<Vec3>& board_points, int width,
                                        int height) {
  CameraCalibrationResult r;
  r.views = static_cast<int>(views.size());
  if (views.size() < 3) {
    r.message = "calibrateCamera needs at least 3 views, got " + std::to_string(views.size());
    return r;
  }
  for (const auto& v : views) {
    VERGE_THROW_IF(v.size() != board_points.size(), "CalibrateCamera: a view has "
                                                        << v.size() << " points, the board "
                                                        << board_points.size());
  }
  cv::Mat K, D;
  std::vector<cv::Mat> rvecs, tvecs;
  r.rms_px = cv::calibrateCamera(BoardCopies(board_points, views.size()), ToCv(views),
                                 cv::Size(width, height), K, D, rvecs, tvecs, cv::CALIB_FIX_K3);
  r.intrinsics = FromCv(K, D, width, height);
  r.ok = std::isfinite(r.rms_px) && r.rms_px < 5.0;
  if (!r.ok) r.message = "calibrateCamera reprojection RMS " + std::to_string(r.rms_px) + " px";
  return r;
}

StereoCalibrationResult CalibrateStereo(const std::vector<std::vector<Vec2>>& left_views,
                                        const std::vector<std::vector<Vec2>>& right_views,
                                        const std::vector<Vec3>& board_points,
                                        const CameraIntrinsics& left,
                                        const CameraIntrinsics& right) {
  StereoCalibrationResult r;
  r.views = static_cast<int>(left_views.size());
  r.left = left;
  r.right = right;
  if (left_views.size() != right_views.size() || left_views.empty()) {
    r.message = "stereoCalibrate needs the same non-zero number of views in both cameras";
    return r;
  }
  cv::Mat K1 = CameraMatrix(left), D1 = DistortionVector(left);
  cv::Mat K2 = CameraMatrix(right), D2 = DistortionVector(right);
  cv::Mat R, T, E, F;
  r.rms_px = cv::stereoCalibrate(
      BoardCopies(board_points, left_views.size()), ToCv(left_views), ToCv(right_views), K1, D1, K2,
      D2, cv::Size(left.width, left.height), R, T, E, F, cv::CALIB_FIX_INTRINSIC);
  Mat3 Re;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) Re(i, j) = R.at<double>(i, j);
  }
  r.right_T_left.linear() = Re;
  r.right_T_left.translation() = Vec3(T.at<double>(0), T.at<double>(1), T.at<double>(2));
  r.ok = std::isfinite(r.rms_px) && r.rms_px < 5.0;
  if (!r.ok) r.message = "stereoCalibrate reprojection RMS " + std::to_string(r.rms_px) + " px";
  return r;
}

PointObservation ParallelStereoPoint(const Vec2& pixel_left, const Vec2& pixel_right,
                                     const CameraIntrinsics& left, const CameraIntrinsics& right,
                                     double baseline_m, const Pose3& head_T_cam_left,
                                     double sigma_px) {
  auto formula = [&](const Vec2& pl, const Vec2& pr) -> Vec3 {
    const Vec2 xl = left.NormalizedFromPixel(pl), xr = right.NormalizedFromPixel(pr);
    const double z = baseline_m / (xl.x() - xr.x());
    return head_T_cam_left * Vec3(xl.x() * z, 0.5 * (xl.y() + xr.y()) * z, z);
  };
  const double disparity =
      left.NormalizedFromPixel(pixel_left).x() - right.NormalizedFromPixel(pixel_right).x();
  if (!(disparity > 0)) return Invalid("photogrammetry");
  PointObservation o;
  o.method = "photogrammetry";
  o.p_in_head = formula(pixel_left, pixel_right);
  o.covariance = PropagatePixelNoise(formula, pixel_left, pixel_right, sigma_px);
  return o;
}

PointObservation TriangulateStereoPoint(const Vec2& pixel_left, const Vec2& pixel_right,
                                        const StereoCalibrationResult& stereo,
                                        const Pose3& head_T_cam_left, double sigma_px) {
  const cv::Mat K1 = CameraMatrix(stereo.left), D1 = DistortionVector(stereo.left);
  const cv::Mat K2 = CameraMatrix(stereo.right), D2 = DistortionVector(stereo.right);
  cv::Mat P1 = cv::Mat::eye(3, 4, CV_64F), P2(3, 4, CV_64F);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) P2.at<double>(i, j) = stereo.right_T_left.linear()(i, j);
    P2.at<double>(i, 3) = stereo.right_T_left.translation()[i];
  }
  auto triangulate = [&](const Vec2& pl, const Vec2& pr) -> Vec3 {
    std::vector<cv::Point2d> in_l{{pl.x(), pl.y()}}, in_r{{pr.x(), pr.y()}}, nl, nr;
    cv::undistortPoints(in_l, nl, K1, D1);
    cv::undistortPoints(in_r, nr, K2, D2);
    cv::Mat X;
    cv::triangulatePoints(P1, P2, nl, nr, X);
    const double w = X.at<double>(3);
    return head_T_cam_left * Vec3(X.at<double>(0) / w, X.at<double>(1) / w, X.at<double>(2) / w);
  };
  PointObservation o;
  o.method = "triangulation";
  o.p_in_head = triangulate(pixel_left, pixel_right);
  const Vec3 p_cam = head_T_cam_left.inverse() * o.p_in_head;
  if (!AllFinite(o.p_in_head) || !(p_cam.z() > 0)) return Invalid("triangulation");
  o.covariance = PropagatePixelNoise(triangulate, pixel_left, pixel_right, sigma_px);
  return o;
}

BearingObservation PhotogrammetryBearing(const HeadCalibration& calibration,
                                         const JointVector& encoders,
                                         const JointVector& resolution_rad, const Vec2& pixel_left,
                                         const Vec2& pixel_right, double sigma_px) {
  BearingObservation o;
  o.method = "photogrammetry";
  o.encoders = encoders;
  const Vec2 xl = calibration.left.NormalizedFromPixel(pixel_left);
  const Vec2 xr = calibration.right.NormalizedFromPixel(pixel_right);
  o.xn = Vec4(xl.x(), xl.y(), xr.x(), xr.y());
  const Vec4 var_e = CentringVariance(calibration, sigma_px);
  o.covariance = Eigen::Matrix4d::Zero();
  o.covariance.diagonal() = var_e;
  if (!resolution_rad.isZero()) {
    // The bearing's sensitivity to the joints at the observed point: approximate the point
    // by the midpoint of the rays' closest points (only the Jacobian needs it). The rays'
    // directions are unit, so ClosestPointsOfLines' denominator is sin^2 of the angle
    // between them: rays within 1e-6 rad of parallel (sin^2 <= kParallelSin2) give no
    // point, and the covariance stays the centring term alone.
    constexpr double kParallelSin2 = 1e-12;
    const HeadKinematics k(calibration.geometry);
    const JointVector q = k.TrueFromEncoder(encoders);
    const Pose3 l = k.HeadTCamera(q, Side::kLeft), r = k.HeadTCamera(q, Side::kRight);
    const Vec3 dl = l.linear() * Vec3(xl.x(), xl.y(), 1).normalized();
    const Vec3 dr = r.linear() * Vec3(xr.x(), xr.y(), 1).normalized();
    double s = 0.0, t = 0.0;
    if (ClosestPointsOfLines<double>(l.translation(), dl, r.translation(), dr, &s, &t,
                                     kParallelSin2)) {
      const Vec3 p = 0.5 * (l.translation() + s * dl + r.translation() + t * dr);
      Eigen::Matrix4d Jq;
      k.Residual(q, p, &Jq, nullptr);
      o.covariance = BearingCovariance(Jq, resolution_rad, var_e);
    }
  }
  return o;
}

}  // namespace verge::measurement
