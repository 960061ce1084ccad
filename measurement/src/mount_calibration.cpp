#include "verge/measurement/mount_calibration.hpp"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <sstream>

#include "opencv_convert.hpp"
#include "verge/common/error.hpp"
#include "verge/common/random.hpp"
#include "verge/common/units.hpp"
#include "verge/measurement/photogrammetry.hpp"

namespace verge::measurement {

// ---------------------------------------------------------------------------------------
bool ImageBoardDetector::Detect(const StereoFrame& frame, Side side, std::vector<Vec2>* corners,
                                std::string* reason) {
  const Image& image = side == Side::kLeft ? frame.left : frame.right;
  if (image.empty() || image.channels != 1) {
    *reason = "no 8-bit grey image";
    return false;
  }
  if (!DetectCheckerboard(image, rows_, cols_, corners)) {
    *reason = "checkerboard of " + std::to_string(rows_) + "x" + std::to_string(cols_) +
              " inner corners not found";
    return false;
  }
  return true;
}

SyntheticBoardDetector::SyntheticBoardDetector(TruthPixels truth, double sigma_px,
                                               std::uint64_t seed)
    : truth_(std::move(truth)), sigma_px_(sigma_px), seed_(seed) {}

bool SyntheticBoardDetector::Detect(const StereoFrame&, Side side, std::vector<Vec2>* corners,
                                    std::string* reason) {
  Rng rng(DeriveSeed(seed_, calls_++));
  const auto px = truth_(side);
  if (!px) {
    *reason = "board not wholly in view";
    return false;
  }
  *corners = *px;
  for (Vec2& p : *corners) p += sigma_px_ * Vec2(StandardNormal(rng), StandardNormal(rng));
  return true;
}

// ---------------------------------------------------------------------------------------
void MountCalibrationOptions::Validate() const {
  VERGE_THROW_IF(
      board_points.size() < 6,
      "MountCalibrationOptions.board_points needs at least 6 corners, got " << board_points.size());
  for (const Vec3& p : board_points) {
    VERGE_THROW_IF(!p.allFinite(), "MountCalibrationOptions.board_points has a non-finite point");
  }
  VERGE_THROW_IF(board_distances_guess_m.empty() || board_distances_guess_m.size() > 10,
                 "MountCalibrationOptions.board_distances_guess_m needs 1 to 10 placements");
  for (double d : board_distances_guess_m) {
    VERGE_THROW_IF(
        !(d > 0.1 && d < 20),
        "MountCalibrationOptions.board_distances_guess_m must be in (0.1, 20) m, got " << d);
  }
  VERGE_THROW_IF(views < 3 || views > 500, "MountCalibrationOptions.views must be in [3, 500]");
  VERGE_THROW_IF(!(spread_rad > 0 && spread_rad <= DegToRad(30.0)),
                 "MountCalibrationOptions.spread_rad must be in (0, 30 deg]");
  VERGE_THROW_IF(!(margin_px >= 0), "MountCalibrationOptions.margin_px must be >= 0");
  VERGE_THROW_IF(!(initial_corner_sigma_px > 0),
                 "MountCalibrationOptions.initial_corner_sigma_px must be > 0");
  VERGE_THROW_IF(!(offset_prior_m > 0), "MountCalibrationOptions.offset_prior_m must be > 0");
  VERGE_THROW_IF(!(angle_prior_rad > 0), "MountCalibrationOptions.angle_prior_rad must be > 0");
  VERGE_THROW_IF(!(max_rms_px > 0), "MountCalibrationOptions.max_rms_px must be > 0");
  VERGE_THROW_IF(!(principal_point_prior_px > 0) || !(focal_scale_prior > 0) ||
                     !(distortion_prior > 0) || !(tangential_prior > 0),
                 "MountCalibrationOptions: the intrinsic priors must be > 0");
}

std::string MountCalibrationSummary::BriefReport() const {
  std::ostringstream os;
  os.precision(4);
  os << "mount calibration " << (ok ? "OK" : "FAILED") << ": " << views << " views, " << frames
     << " frames";
  if (ok) {
    for (int s = 0; s < 2; ++s) {
      const CameraMountEstimate& e = s == 0 ? left : right;
      os << (s == 0 ? "; left" : "; right") << " zero change " << RadToDeg(e.zero_change_rad)
         << " +- " << RadToDeg(e.sigma_zero_rad) << " deg, pitch " << RadToDeg(e.pitch_rad)
         << ", roll " << RadToDeg(e.roll_rad) << " deg, offset (" << 1e3 * e.offset_m.x() << ", "
         << 1e3 * e.offset_m.y() << ", " << 1e3 * e.offset_m.z() << ") +- ("
         << 1e3 * e.sigma_offset_m.x() << ", " << 1e3 * e.sigma_offset_m.y() << ", "
         << 1e3 * e.sigma_offset_m.z() << ") mm, principal point change ("
         << e.principal_point_change_px.x() << ", " << e.principal_point_change_px.y()
         << ") px, RMS " << e.rms_px << " px";
    }
    os << "; zero sum +- " << RadToDeg(sigma_zero_sum_rad) << " deg, difference +- "
       << RadToDeg(sigma_zero_difference_rad) << " deg; corner sigma " << corner_sigma_px << " px";
  }
  if (!message.empty()) os << "; " << message;
  return os.str();
}

namespace {

using internal::CameraMatrix;
using internal::DistortionVector;

// Per camera: vergence zero change, mount pitch, roll, offset x, y, z, then the intrinsic
// corrections principal point dcx, dcy (px), focal scale ds (fx, fy times 1 + ds), dk1, dk2,
// dp1, dp2 (the layout of CalibrationErrorNames).
constexpr int kCamParams = 13;
constexpr int kMountParams = 6;

// One view: its board placement, the encoders and the corners in both cameras (pixels).
struct View {
  int placement = 0;
  JointVector encoders = JointVector::Zero();
  std::vector<Vec2> pixels[2];
};

// The calibration with each camera's mount yaw moved into its vergence zero (the same
// rotation about the vergence axis): left zero + yaw, right zero - yaw; the offset, which
// the verge frame carries, turns with it.
HeadCalibration YawIntoZeros(HeadCalibration c) {
  HeadGeometry& g = c.geometry;
  for (Side s : {Side::kLeft, Side::kRight}) {
    Vec3& ypr = s == Side::kLeft ? g.left_mount_ypr : g.right_mount_ypr;
    Vec3& off = s == Side::kLeft ? g.left_mount_offset_m : g.right_mount_offset_m;
    const double yaw = ypr.x();
    g.joint_zero[s == Side::kLeft ? kVergeLeft : kVergeRight] += s == Side::kLeft ? yaw : -yaw;
    off = Eigen::AngleAxisd(-yaw, Vec3::UnitZ()) * off;
    ypr.x() = 0.0;
  }
  return c;
}

// The geometry with mounts reset: its HeadTCamera is head_T_verge * N.
HeadGeometry WithoutMounts(HeadGeometry g) {
  g.left_mount_ypr = g.right_mount_ypr = Vec3::Zero();
  g.left_mount_offset_m = g.right_mount_offset_m = Vec3::Zero();
  return g;
}

// cam_T_board by cv::solvePnP; false when OpenCV fails.
bool SolvePnp(const std::vector<Vec3>& board, const std::vector<Vec2>& px,
              const CameraIntrinsics& cam, Pose3* cam_T_board) {
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  for (const Vec3& p : board) obj.emplace_back(p.x(), p.y(), p.z());
  for (const Vec2& p : px) img.emplace_back(p.x(), p.y());
  cv::Mat rvec, tvec;
  bool ok = false;
  try {
    ok = cv::solvePnP(obj, img, CameraMatrix(cam), DistortionVector(cam), rvec, tvec, false,
                      cv::SOLVEPNP_ITERATIVE);
  } catch (const cv::Exception&) {
    return false;
  }
  if (!ok) return false;
  cv::Mat Rcv;
  cv::Rodrigues(rvec, Rcv);
  *cam_T_board = Pose3::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) cam_T_board->linear()(r, c) = Rcv.at<double>(r, c);
    cam_T_board->translation()[r] = tvec.at<double>(r);
  }
  return cam_T_board->matrix().allFinite() && cam_T_board->translation().z() > 0;
}

// Predicted pixels of the board points for a camera pose; nullopt when one is outside
// the image by margin.
std::optional<std::vector<Vec2>> PredictBoard(const std::vector<Vec3>& board,
                                              const Pose3& head_T_board, const Pose3& head_T_cam,
                                              const CameraIntrinsics& cam, double margin_px) {
  std::vector<Vec2> out;
  const Pose3 cam_T_board = head_T_cam.inverse() * head_T_board;
  for (const Vec3& p : board) {
    const auto px = cam.Project(cam_T_board * p);
    if (!px || !cam.InImage(*px, margin_px)) return std::nullopt;
    out.push_back(*px);
  }
  return out;
}

// The checkerboard finder may return the corners of a symmetric-looking board in reverse
// order; put them in the order that matches the prediction.
void MatchOrder(const std::vector<Vec2>& predicted, std::vector<Vec2>* corners) {
  if (corners->size() != predicted.size() || predicted.empty()) return;
  double forward = 0, reverse = 0;
  const size_t n = predicted.size();
  for (size_t k = 0; k < n; ++k) {
    forward += ((*corners)[k] - predicted[k]).squaredNorm();
    reverse += ((*corners)[n - 1 - k] - predicted[k]).squaredNorm();
  }
  if (reverse < forward) std::reverse(corners->begin(), corners->end());
}

// Reprojection of one board corner in one camera of one view, in pixels / sigma, through
// the full camera model (OpenCV distortion) with the intrinsic corrections. The verging
// loop centres targets on the principal point: a principal point error is not a camera
// turn over the whole image (x' = x - theta - theta x^2), so the fit must estimate it rather
// than bend the mount to absorb it. Parameters: board rotation change w (head_R_board =
// R0 * Exp(w)), board translation, the camera's parameters, the view's joint corrections.
struct CornerCost {
  CornerCost(const HeadGeometry& g, Side side, const Vec3& x_in_board, const Vec2& pixel,
             const JointVector& q_from_encoders, const Mat3& R0, const CameraIntrinsics& cam,
             double sigma_px)
      : g(g),
        side(side),
        x(x_in_board),
        px(pixel),
        q0(q_from_encoders),
        R0(R0),
        cam(cam),
        inv_sigma(1.0 / sigma_px) {}

  template <typename T>
  bool operator()(const T* w, const T* tb, const T* c, const T* dq, T* residual) const {
    using V3 = Eigen::Matrix<T, 3, 1>;
    using M3 = Eigen::Matrix<T, 3, 3>;
    const V3 xb = x.cast<T>();
    V3 rotated;
    ceres::AngleAxisRotatePoint(w, xb.data(), rotated.data());
    const V3 p_head = R0.cast<T>() * rotated + V3(tb[0], tb[1], tb[2]);
    T q[4];
    for (int j = 0; j < 4; ++j) q[j] = T(q0[j]) + dq[j];
    const int verge = side == Side::kLeft ? kVergeLeft : kVergeRight;
    q[verge] -= c[0];  // the zero grows by c[0]: the true angle shrinks by it
    M3 head_R_verge;
    V3 head_t_verge;
    HeadFromVerge<T>(g, q, T(g.baseline_m), side, &head_R_verge, &head_t_verge);
    const M3 verge_R_cam = MountRotationOf<T>(T(0), c[1], c[2]);
    const V3 offset(c[3], c[4], c[5]);
    const M3 head_R_cam = head_R_verge * verge_R_cam;
    const V3 head_t_cam = head_t_verge + head_R_verge * offset;
    const V3 p_cam = head_R_cam.transpose() * (p_head - head_t_cam);
    if (!(p_cam.z() > T(1e-6))) return false;
    const T xn = p_cam.x() / p_cam.z(), yn = p_cam.y() / p_cam.z();
    const T k1 = T(cam.distortion[0]) + c[9], k2 = T(cam.distortion[1]) + c[10];
    // Tangential terms too: near the centre a p1/p2 error shifts the image as a principal
    // point error would, so a fit without them biases cx, cy and the vergence zeros.
    const T p1 = T(cam.distortion[2]) + c[11], p2 = T(cam.distortion[3]) + c[12];
    const T k3 = T(cam.distortion[4]);
    const T r2 = xn * xn + yn * yn;
    const T radial = T(1) + r2 * (k1 + r2 * (k2 + r2 * k3));
    const T xd = xn * radial + T(2) * p1 * xn * yn + p2 * (r2 + T(2) * xn * xn);
    const T yd = yn * radial + p1 * (r2 + T(2) * yn * yn) + T(2) * p2 * xn * yn;
    const T scale = T(1) + c[8];
    residual[0] = T(inv_sigma) * (T(cam.fx) * scale * xd + T(cam.cx) + c[6] - T(px.x()));
    residual[1] = T(inv_sigma) * (T(cam.fy) * scale * yd + T(cam.cy) + c[7] - T(px.y()));
    return true;
  }

  const HeadGeometry& g;
  Side side;
  Vec3 x;
  Vec2 px;
  JointVector q0;
  Mat3 R0;
  CameraIntrinsics cam;
  double inv_sigma;
};

// x / sigma, per component: the priors of the joint corrections and the mount parameters.
template <int N>
struct DiagonalPrior {
  explicit DiagonalPrior(const Eigen::Matrix<double, N, 1>& sigma) : inv(sigma.cwiseInverse()) {}
  template <typename T>
  bool operator()(const T* x, T* r) const {
    for (int i = 0; i < N; ++i) r[i] = x[i] * T(inv[i]);
    return true;
  }
  Eigen::Matrix<double, N, 1> inv;
};

struct Solution {
  std::vector<std::array<double, 3>> w;  // per placement
  std::vector<Vec3> tb;
  double cam[2][kCamParams] = {};
  std::vector<JointVector> dq;
};

struct Solved {
  bool ok = false;
  double rms_px[2] = {0, 0};
  double sum_sq_px = 0;
  int residuals = 0;
  int iterations = 0;
  std::string message;
};

// The parameters of one solve in ONE buffer, in a fixed layout: both cameras, then per
// placement the board's rotation change and translation, then per view the joint
// correction. ceres::Covariance orders the parameter blocks by their addresses; blocks in
// separate allocations would make its rounding, and so the last bits of every result,
// depend on the heap's history (a bench with 1 or 2 threads, or a second run in the same
// process, gave different bits).
class PackedSolution {
 public:
  explicit PackedSolution(const Solution& s)
      : placements_(static_cast<int>(s.w.size())),
        buffer_(2 * kCamParams + 6 * s.w.size() + 4 * s.dq.size()) {
    for (int c = 0; c < 2; ++c) std::copy(s.cam[c], s.cam[c] + kCamParams, cam(c));
    for (int b = 0; b < placements_; ++b) {
      std::copy(s.w[b].begin(), s.w[b].end(), w(b));
      std::copy(s.tb[b].data(), s.tb[b].data() + 3, tb(b));
    }
    for (size_t i = 0; i < s.dq.size(); ++i)
      std::copy(s.dq[i].data(), s.dq[i].data() + 4, dq(static_cast<int>(i)));
  }
  double* cam(int c) { return buffer_.data() + c * kCamParams; }
  double* w(int b) { return buffer_.data() + 2 * kCamParams + 6 * b; }
  double* tb(int b) { return w(b) + 3; }
  double* dq(int i) { return buffer_.data() + 2 * kCamParams + 6 * placements_ + 4 * i; }
  void Unpack(Solution* s) {
    for (int c = 0; c < 2; ++c) std::copy(cam(c), cam(c) + kCamParams, s->cam[c]);
    for (int b = 0; b < placements_; ++b) {
      std::copy(w(b), w(b) + 3, s->w[b].begin());
      std::copy(tb(b), tb(b) + 3, s->tb[b].data());
    }
    for (size_t i = 0; i < s->dq.size(); ++i) {
      const double* d = dq(static_cast<int>(i));
      std::copy(d, d + 4, s->dq[i].data());
    }
  }

 private:
  int placements_;
  std::vector<double> buffer_;
};

// Builds and solves the bundle adjustment; fills `covariance[0..2]` (left, right, left-right
// cross) of the camera parameters when asked.
Solved SolveMounts(const HeadCalibration& base, const std::vector<View>& views,
                   const std::vector<Vec3>& board, const std::vector<Mat3>& R0, double sigma_px,
                   const MountCalibrationOptions& o, const JointVector& resolution, Solution* x,
                   Eigen::Matrix<double, kCamParams, kCamParams, Eigen::RowMajor>* covariance) {
  x->dq.resize(views.size(), JointVector::Zero());
  PackedSolution p(*x);
  ceres::Problem problem;
  const Vec4 sigma_q = resolution / std::sqrt(12.0);
  Eigen::Matrix<double, kCamParams, 1> sigma_cam;
  const double a = o.angle_prior_rad, d = o.offset_prior_m;
  sigma_cam << a, a, a, d, d, d, o.principal_point_prior_px, o.principal_point_prior_px,
      o.focal_scale_prior, o.distortion_prior, o.distortion_prior, o.tangential_prior,
      o.tangential_prior;
  for (size_t i = 0; i < views.size(); ++i) {
    const JointVector q0 = views[i].encoders - base.geometry.joint_zero;
    for (int s = 0; s < 2; ++s) {
      const Side side = s == 0 ? Side::kLeft : Side::kRight;
      const CameraIntrinsics& cam = s == 0 ? base.left : base.right;
      for (size_t k = 0; k < board.size(); ++k) {
        auto* cost = new ceres::AutoDiffCostFunction<CornerCost, 2, 3, 3, kCamParams, 4>(
            new CornerCost(base.geometry, side, board[k], views[i].pixels[s][k], q0,
                           R0[views[i].placement], cam, sigma_px));
        const int b = views[i].placement;
        problem.AddResidualBlock(cost, nullptr, p.w(b), p.tb(b), p.cam(s), p.dq(i));
      }
    }
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<DiagonalPrior<4>, 4, 4>(new DiagonalPrior<4>(sigma_q)),
        nullptr, p.dq(i));
  }
  for (int s = 0; s < 2; ++s) {
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<DiagonalPrior<kCamParams>, kCamParams, kCamParams>(
            new DiagonalPrior<kCamParams>(sigma_cam)),
        nullptr, p.cam(s));
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_SCHUR;
  so.max_num_iterations = 100;
  so.function_tolerance = 1e-12;
  so.parameter_tolerance = 1e-12;
  so.gradient_tolerance = 1e-14;
  so.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  p.Unpack(x);
  Solved out;
  out.iterations = static_cast<int>(summary.iterations.size());
  if (!summary.IsSolutionUsable()) {
    out.message = "the bundle adjustment failed: " + summary.message;
    return out;
  }
  // Corner residuals in pixels, per camera.
  double ss[2] = {0, 0};
  int n[2] = {0, 0};
  for (size_t i = 0; i < views.size(); ++i) {
    const JointVector q0 = views[i].encoders - base.geometry.joint_zero;
    for (int s = 0; s < 2; ++s) {
      const CameraIntrinsics& cam = s == 0 ? base.left : base.right;
      for (size_t k = 0; k < board.size(); ++k) {
        const int b = views[i].placement;
        const CornerCost c(base.geometry, s == 0 ? Side::kLeft : Side::kRight, board[k],
                           views[i].pixels[s][k], q0, R0[b], cam, 1.0);
        double r[2];
        if (!c(p.w(b), p.tb(b), p.cam(s), p.dq(i), r)) {
          out.message = "a board corner lies behind its camera after the fit";
          return out;
        }
        ss[s] += r[0] * r[0] + r[1] * r[1];
        n[s] += 2;
      }
    }
  }
  for (int s = 0; s < 2; ++s) out.rms_px[s] = std::sqrt(ss[s] / std::max(1, n[s]));
  out.sum_sq_px = ss[0] + ss[1];
  out.residuals = n[0] + n[1];
  if (covariance) {
    ceres::Covariance::Options co;
    co.algorithm_type = ceres::DENSE_SVD;
    co.null_space_rank = -1;
    ceres::Covariance cov(co);
    std::vector<std::pair<const double*, const double*>> blocks = {
        {p.cam(0), p.cam(0)}, {p.cam(1), p.cam(1)}, {p.cam(0), p.cam(1)}};
    if (!cov.Compute(blocks, &problem)) {
      out.message = "the covariance of the mount parameters could not be computed";
      return out;
    }
    for (int s = 0; s < 2; ++s) {
      cov.GetCovarianceBlock(p.cam(s), p.cam(s), covariance[s].data());
    }
    cov.GetCovarianceBlock(p.cam(0), p.cam(1), covariance[2].data());
  }
  out.ok = true;
  return out;
}

// cv::calibrateHandEye for one camera: verge_T_cam from head_T_verge (encoders, believed
// zeros) and cam_T_board (solvePnP) of every view of the first placement. False when OpenCV fails
// or the answer is not a plausible mount (angles over 10 deg or an offset over 5 cm).
bool HandEye(const HeadCalibration& base, const std::vector<View>& views,
             const std::vector<Vec3>& board, Side side, double cam_params[kMountParams]) {
  const HeadGeometry bare = WithoutMounts(base.geometry);
  const CameraIntrinsics& cam = side == Side::kLeft ? base.left : base.right;
  const int s = static_cast<int>(side);
  std::vector<cv::Mat> Rg, tg, Rt, tt;
  for (const View& v : views) {
    if (v.placement != 0) continue;  // hand-eye needs one fixed target
    Pose3 cam_T_board;
    if (!SolvePnp(board, v.pixels[s], cam, &cam_T_board)) continue;
    const Pose3 head_T_verge =
        HeadKinematics(bare).HeadTVerge(v.encoders - base.geometry.joint_zero, side);
    cv::Mat R1(3, 3, CV_64F), t1(3, 1, CV_64F), R2(3, 3, CV_64F), t2(3, 1, CV_64F);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        R1.at<double>(r, c) = head_T_verge.linear()(r, c);
        R2.at<double>(r, c) = cam_T_board.linear()(r, c);
      }
      t1.at<double>(r) = head_T_verge.translation()[r];
      t2.at<double>(r) = cam_T_board.translation()[r];
    }
    Rg.push_back(R1), tg.push_back(t1), Rt.push_back(R2), tt.push_back(t2);
  }
  if (Rg.size() < 3) return false;
  cv::Mat Rx, tx;
  try {
    cv::calibrateHandEye(Rg, tg, Rt, tt, Rx, tx, cv::CALIB_HAND_EYE_PARK);
  } catch (const cv::Exception&) {
    return false;
  }
  Mat3 R;
  Vec3 t;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R(r, c) = Rx.at<double>(r, c);
    t[r] = tx.at<double>(r);
  }
  if (!R.allFinite() || !t.allFinite()) return false;
  const Vec3 ypr = MountYprFromRotation(R);
  const double yaw = ypr.x();
  const Vec3 offset = Eigen::AngleAxisd(-yaw, Vec3::UnitZ()) * t;
  if (ypr.cwiseAbs().maxCoeff() > DegToRad(10) || offset.norm() > 0.05) return false;
  cam_params[0] = side == Side::kLeft ? yaw : -yaw;
  cam_params[1] = ypr.y();
  cam_params[2] = ypr.z();
  for (int i = 0; i < 3; ++i) cam_params[3 + i] = offset[i];
  return true;
}

// Grabs a stereo frame and detects the board in both cameras: the view's corners and
// encoders. False with the reason when the grab or a detection fails.
bool GrabBoth(HeadDriver& head, BoardDetector& detector, size_t board_points, View* view,
              std::string* reason, int* frames) {
  StereoFrame frame;
  const HeadStatus g = head.Grab(&frame);
  ++*frames;
  if (g != HeadStatus::kOk) {
    *reason = std::string("grab: ") + HeadStatusName(g);
    return false;
  }
  for (int s = 0; s < 2; ++s) {
    if (!detector.Detect(frame, s == 0 ? Side::kLeft : Side::kRight, &view->pixels[s], reason)) {
      *reason = std::string(s == 0 ? "left" : "right") + " camera: " + *reason;
      return false;
    }
    if (view->pixels[s].size() != board_points) {
      *reason = std::string(s == 0 ? "left" : "right") +
                " camera: " + std::to_string(view->pixels[s].size()) + " corners for " +
                std::to_string(board_points) + " board points";
      return false;
    }
  }
  view->encoders = frame.encoders;
  return true;
}

// The head settings (true angles) of one placement: the one centred on the board, then
// seeded draws within spread_rad that keep the board in view of both cameras and the
// encoders inside the joint range.
std::vector<JointVector> DrawSettings(const HeadKinematics& k, const HeadCalibration& base,
                                      const HeadSpec& spec, const MountCalibrationOptions& options,
                                      const Pose3& head_T_board, const JointVector& q_centre,
                                      int placement) {
  const std::vector<Vec3>& board = options.board_points;
  std::vector<JointVector> settings = {q_centre};
  Rng rng(DeriveSeed(options.seed, static_cast<std::uint64_t>(placement)));
  const double spread = options.spread_rad;
  for (int attempt = 0;
       static_cast<int>(settings.size()) < options.views && attempt < 100 * options.views;
       ++attempt) {
    JointVector q = q_centre;
    for (int j = 0; j < 4; ++j) q[j] += spread * Uniform(rng, -1.0, 1.0);
    const JointVector enc = k.EncoderFromTrue(q);
    if ((enc.array() < spec.min_rad.array()).any() || (enc.array() > spec.max_rad.array()).any()) {
      continue;
    }
    if (!PredictBoard(board, head_T_board, k.HeadTCamera(q, Side::kLeft), base.left,
                      options.margin_px) ||
        !PredictBoard(board, head_T_board, k.HeadTCamera(q, Side::kRight), base.right,
                      options.margin_px)) {
      continue;
    }
    settings.push_back(q);
  }
  return settings;
}

// The views of board placement b: aim straight ahead at the guessed distance and find the
// board in both cameras (its pose from solvePnP), draw the head settings, visit them.
// Appends the views, sets head_T_board; returns "" or what went wrong (prefixed `where`),
// with too_few_views set when the board was found in fewer than 3 settings.
std::string CollectPlacement(HeadDriver& head, BoardDetector& detector, const HeadCalibration& base,
                             const MountCalibrationOptions& options, int b,
                             const std::string& where, std::vector<View>* views,
                             Pose3* head_T_board, int* frames, bool* too_few_views) {
  const HeadKinematics k(base.geometry);
  const std::vector<Vec3>& board = options.board_points;
  Vec3 centre = Vec3::Zero();
  for (const Vec3& p : board) centre += p / static_cast<double>(board.size());
  // 1. Aim straight ahead at the guessed distance and find the board in both cameras.
  const double d = options.board_distances_guess_m[b];
  const double v0 = std::atan2(0.5 * base.geometry.baseline_m, d);
  HeadStatus hs = head.MoveTo(k.EncoderFromTrue(JointVector(0, 0, v0, v0)));
  if (hs != HeadStatus::kOk) return where + "move to the start: " + HeadStatusName(hs);
  View first;
  std::string reason;
  if (!GrabBoth(head, detector, board.size(), &first, &reason, frames)) {
    return where + "the board is not seen by both cameras at the start: " + reason;
  }
  Pose3 cam_T_board;
  if (!SolvePnp(board, first.pixels[0], base.left, &cam_T_board)) {
    return where + "solvePnP failed on the first view of the board";
  }
  *head_T_board = k.HeadTCamera(k.TrueFromEncoder(first.encoders), Side::kLeft) * cam_T_board;
  const auto q_centre = k.InverseFixate(*head_T_board * centre);
  if (!q_centre) return where + "the board centre cannot be fixated";
  // 2. The head settings.
  const std::vector<JointVector> settings =
      DrawSettings(k, base, head.spec(), options, *head_T_board, *q_centre, b);
  // 3. Visit them.
  int found = 0;
  for (size_t i = 0; i < settings.size(); ++i) {
    hs = head.MoveTo(k.EncoderFromTrue(settings[i]));
    if (hs != HeadStatus::kOk) {
      options.logger.Debug("mount calibration: setting " + std::to_string(i) + ": " +
                           HeadStatusName(hs));
      continue;
    }
    View v;
    v.placement = b;
    if (!GrabBoth(head, detector, board.size(), &v, &reason, frames)) {
      options.logger.Debug("mount calibration: setting " + std::to_string(i) + ": " + reason);
      continue;
    }
    const JointVector q = k.TrueFromEncoder(v.encoders);
    for (int s = 0; s < 2; ++s) {
      const Side side = s == 0 ? Side::kLeft : Side::kRight;
      const CameraIntrinsics& cam = s == 0 ? base.left : base.right;
      const auto pred = PredictBoard(board, *head_T_board, k.HeadTCamera(q, side), cam, -1e6);
      if (pred) MatchOrder(*pred, &v.pixels[s]);
    }
    views->push_back(std::move(v));
    ++found;
    options.logger.Info("mount calibration: " + where + "view " + std::to_string(i + 1) + " of " +
                        std::to_string(settings.size()));
  }
  if (found < 3) {
    *too_few_views = true;
    return where + "the board was found in both cameras in only " + std::to_string(found) + " of " +
           std::to_string(settings.size()) + " head settings (3 needed)";
  }
  return "";
}

// 4. The start of the bundle adjustment: hand-eye per camera (the believed mounts when it is
// implausible; the hand-eye figures go to the estimates), then each board's pose under that
// start from the first view of its placement (left camera).
Solution StartingPoint(const HeadCalibration& base, const std::vector<View>& views,
                       const MountCalibrationOptions& options, std::vector<Pose3>* head_T_board,
                       MountCalibrationSummary* out) {
  const std::vector<Vec3>& board = options.board_points;
  Solution x;
  for (int s = 0; s < 2; ++s) {
    const Side side = s == 0 ? Side::kLeft : Side::kRight;
    const HeadGeometry& g = base.geometry;
    const Vec3& ypr = s == 0 ? g.left_mount_ypr : g.right_mount_ypr;
    const Vec3& off = s == 0 ? g.left_mount_offset_m : g.right_mount_offset_m;
    x.cam[s][1] = ypr.y(), x.cam[s][2] = ypr.z();
    for (int i = 0; i < 3; ++i) x.cam[s][3 + i] = off[i];
    double he[kMountParams];
    CameraMountEstimate& e = s == 0 ? out->left : out->right;
    if (HandEye(base, views, board, side, he)) {
      std::copy(he, he + kMountParams, x.cam[s]);
      e.hand_eye_zero_change_rad = he[0];
      e.hand_eye_offset_m = Vec3(he[3], he[4], he[5]);
    } else {
      options.logger.Warning(std::string("mount calibration: the hand-eye start of the ") +
                             (s == 0 ? "left" : "right") +
                             " camera is implausible; starting from the believed mount");
    }
  }
  HeadCalibration start = base;
  HeadGeometry& g = start.geometry;
  g.joint_zero[kVergeLeft] += x.cam[0][0];
  g.joint_zero[kVergeRight] += x.cam[1][0];
  g.left_mount_ypr = Vec3(0, x.cam[0][1], x.cam[0][2]);
  g.right_mount_ypr = Vec3(0, x.cam[1][1], x.cam[1][2]);
  g.left_mount_offset_m = Vec3(x.cam[0][3], x.cam[0][4], x.cam[0][5]);
  g.right_mount_offset_m = Vec3(x.cam[1][3], x.cam[1][4], x.cam[1][5]);
  const HeadKinematics ks(g);
  std::vector<bool> done(head_T_board->size(), false);
  for (const View& v : views) {
    Pose3 cam_T_board;
    if (done[v.placement] || !SolvePnp(board, v.pixels[0], base.left, &cam_T_board)) continue;
    (*head_T_board)[v.placement] =
        ks.HeadTCamera(ks.TrueFromEncoder(v.encoders), Side::kLeft) * cam_T_board;
    done[v.placement] = true;
  }
  return x;
}

using CamCovariance = Eigen::Matrix<double, kCamParams, kCamParams, Eigen::RowMajor>;

// The fitted parameters and their standard deviations into the summary (changes against
// the yaw-folded base; the board poses R0[b] * Exp(w_b), tb_b).
void FillEstimates(const Solution& x, const CamCovariance cov[3], const Solved& solved,
                   const std::vector<Mat3>& R0, MountCalibrationSummary* out) {
  // Cross covariance is row-major from Ceres: element (0, 0) is the same either way.
  out->sigma_zero_sum_rad =
      std::sqrt(std::max(0.0, cov[0](0, 0) + cov[1](0, 0) + 2.0 * cov[2](0, 0)));
  out->sigma_zero_difference_rad =
      std::sqrt(std::max(0.0, cov[0](0, 0) + cov[1](0, 0) - 2.0 * cov[2](0, 0)));
  for (int s = 0; s < 2; ++s) {
    CameraMountEstimate& e = s == 0 ? out->left : out->right;
    e.zero_change_rad = x.cam[s][0];
    e.pitch_rad = x.cam[s][1];
    e.roll_rad = x.cam[s][2];
    e.offset_m = Vec3(x.cam[s][3], x.cam[s][4], x.cam[s][5]);
    e.sigma_zero_rad = std::sqrt(std::max(0.0, cov[s](0, 0)));
    e.sigma_pitch_rad = std::sqrt(std::max(0.0, cov[s](1, 1)));
    e.sigma_roll_rad = std::sqrt(std::max(0.0, cov[s](2, 2)));
    for (int i = 0; i < 3; ++i)
      e.sigma_offset_m[i] = std::sqrt(std::max(0.0, cov[s](3 + i, 3 + i)));
    e.rms_px = solved.rms_px[s];
    e.principal_point_change_px = Vec2(x.cam[s][6], x.cam[s][7]);
    e.focal_scale_change = x.cam[s][8];
    e.distortion_change = Vec2(x.cam[s][9], x.cam[s][10]);
    e.tangential_change = Vec2(x.cam[s][11], x.cam[s][12]);
    e.sigma_principal_point_px =
        Vec2(std::sqrt(std::max(0.0, cov[s](6, 6))), std::sqrt(std::max(0.0, cov[s](7, 7))));
  }
  for (size_t b = 0; b < R0.size(); ++b) {
    Eigen::Matrix3d Rw;
    ceres::AngleAxisToRotationMatrix(x.w[b].data(), Rw.data());
    Pose3 p = Pose3::Identity();
    p.linear() = R0[b] * Rw;
    p.translation() = x.tb[b];
    out->head_T_board.push_back(p);
  }
}

// The calibrated head: the base with the estimated zeros, mounts and intrinsic corrections,
// and the joint error covariance of both cameras (CalibrationErrorNames order, what
// PerturbedCalibration moves). The zero changes in `out` become changes against the input
// calibration (its mount yaw, if any, is in the change).
HeadCalibration CalibratedHead(const HeadCalibration& base, const HeadCalibration& calibration,
                               const CamCovariance cov[3], MountCalibrationSummary* out) {
  HeadCalibration c = base;
  HeadGeometry& g = c.geometry;
  g.joint_zero[kVergeLeft] += out->left.zero_change_rad;
  g.joint_zero[kVergeRight] += out->right.zero_change_rad;
  g.left_mount_ypr = Vec3(0, out->left.pitch_rad, out->left.roll_rad);
  g.right_mount_ypr = Vec3(0, out->right.pitch_rad, out->right.roll_rad);
  g.left_mount_offset_m = out->left.offset_m;
  g.right_mount_offset_m = out->right.offset_m;
  for (int s = 0; s < 2; ++s) {
    const CameraMountEstimate& e = s == 0 ? out->left : out->right;
    CameraIntrinsics& cam = s == 0 ? c.left : c.right;
    cam.cx += e.principal_point_change_px.x();
    cam.cy += e.principal_point_change_px.y();
    cam.fx *= 1.0 + e.focal_scale_change;
    cam.fy *= 1.0 + e.focal_scale_change;
    cam.distortion[0] += e.distortion_change.x();
    cam.distortion[1] += e.distortion_change.y();
    cam.distortion[2] += e.tangential_change.x();
    cam.distortion[3] += e.tangential_change.y();
  }
  out->left.zero_change_rad =
      g.joint_zero[kVergeLeft] - calibration.geometry.joint_zero[kVergeLeft];
  out->right.zero_change_rad =
      g.joint_zero[kVergeRight] - calibration.geometry.joint_zero[kVergeRight];
  c.vergence_zero_sigma_rad = Eigen::Vector2d(out->left.sigma_zero_rad, out->right.sigma_zero_rad);
  static_assert(kCamParams == kCalibrationErrorPerCamera, "the error layout is the fit's");
  Eigen::MatrixXd error(kCalibrationErrorSize, kCalibrationErrorSize);
  error.topLeftCorner(kCamParams, kCamParams) = cov[0];
  error.bottomRightCorner(kCamParams, kCamParams) = cov[1];
  error.topRightCorner(kCamParams, kCamParams) = cov[2];
  error.bottomLeftCorner(kCamParams, kCamParams) = cov[2].transpose();
  c.error_covariance = 0.5 * (error + error.transpose());
  return c;
}

}  // namespace

MountCalibrationSummary CalibrateCameraMounts(HeadDriver& head, BoardDetector& detector,
                                              const HeadCalibration& calibration,
                                              const MountCalibrationOptions& options,
                                              const PlaceBoard& place_board) {
  options.Validate();
  const int placements = static_cast<int>(options.board_distances_guess_m.size());
  VERGE_THROW_IF(
      placements > 1 && !place_board,
      "CalibrateCameraMounts: " << placements << " board placements need a place_board callback");
  MountCalibrationSummary out;
  out.calibrated = calibration;
  const HeadCalibration base = YawIntoZeros(calibration);
  const HeadSpec& spec = head.spec();
  const std::vector<Vec3>& board = options.board_points;

  // 1-3. The views of every placement.
  std::vector<View> views;
  std::vector<Pose3> head_T_board(placements, Pose3::Identity());
  for (int b = 0; b < placements; ++b) {
    const std::string where =
        "board placement " + std::to_string(b + 1) + " of " + std::to_string(placements) + ": ";
    if (place_board && !place_board(b)) {
      out.message = where + "aborted";
      return out;
    }
    bool too_few_views = false;
    const std::string failed = CollectPlacement(head, detector, base, options, b, where, &views,
                                                &head_T_board[b], &out.frames, &too_few_views);
    if (!failed.empty()) {
      if (too_few_views) out.views = static_cast<int>(views.size());
      out.message = failed;
      return out;
    }
  }
  out.views = static_cast<int>(views.size());
  if (views.size() < 6) {
    out.message = "the board was found in both cameras in only " + std::to_string(views.size()) +
                  " head settings (6 needed)";
    return out;
  }

  // 4. The start.
  Solution x = StartingPoint(base, views, options, &head_T_board, &out);
  std::vector<Mat3> R0;
  for (const Pose3& p : head_T_board) {
    R0.push_back(p.linear());
    x.w.push_back({0.0, 0.0, 0.0});
    x.tb.push_back(p.translation());
  }
  const Solution start = x;

  // 5. Bundle adjustment, twice: the second with the corner noise the first one found.
  CamCovariance cov[3];
  Solved solved = SolveMounts(base, views, board, R0, options.initial_corner_sigma_px, options,
                              spec.resolution_rad, &x, nullptr);
  if (!solved.ok) {
    out.message = solved.message;
    return out;
  }
  // The joint corrections have their priors; the boards and the mounts are free.
  const int free_params = 6 * placements + 2 * kMountParams;
  const double sigma =
      std::max(1e-3, std::sqrt(solved.sum_sq_px / std::max(1, solved.residuals - free_params)));
  x = start;
  solved = SolveMounts(base, views, board, R0, sigma, options, spec.resolution_rad, &x, cov);
  out.ceres_iterations = solved.iterations;
  if (!solved.ok) {
    out.message = solved.message;
    return out;
  }
  out.corner_sigma_px = sigma;
  FillEstimates(x, cov, solved, R0, &out);
  if (std::max(out.left.rms_px, out.right.rms_px) > options.max_rms_px) {
    std::ostringstream os;
    os << "the board corners do not fit the head model: RMS " << out.left.rms_px << " / "
       << out.right.rms_px << " px (over " << options.max_rms_px
       << " px: a board that moved, or wrong intrinsics?)";
    out.message = os.str();
    return out;
  }
  out.calibrated = CalibratedHead(base, calibration, cov, &out);
  out.ok = true;
  return out;
}

}  // namespace verge::measurement
