#include "verge/measurement/calibration.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "verge/common/error.hpp"
#include "verge/common/json.hpp"
#include "verge/common/units.hpp"

namespace verge::measurement {

// ---------------------------------------------------------------------------------------
bool ImageCrossDetector::Detect(const StereoFrame& frame, Side side, std::array<Vec2, 3>* pixels,
                                std::string* reason) {
  const Image& image = side == Side::kLeft ? frame.left : frame.right;
  if (image.empty() || image.channels != 1) {
    *reason = "no 8-bit grey image";
    return false;
  }
  const cv::Mat img(image.height, image.width, CV_8UC1,
                    const_cast<std::uint8_t*>(image.pixels.data()));
  cv::Mat bright;
  cv::threshold(img, bright, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(bright, labels, stats, centroids, 8, CV_32S);
  int plate = -1, best = 0;
  for (int i = 1; i < n; ++i) {
    const int area = stats.at<int>(i, cv::CC_STAT_AREA);
    if (area > best) best = area, plate = i;
  }
  if (plate < 0) {
    *reason = "no bright plate";
    return false;
  }
  // The plate with its holes filled; the holes are the crosses.
  const cv::Mat plate_mask = labels == plate;
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(plate_mask.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  cv::Mat filled = cv::Mat::zeros(img.size(), CV_8UC1);
  cv::drawContours(filled, contours, -1, cv::Scalar(255), cv::FILLED);
  const cv::Mat holes = filled & ~plate_mask;
  cv::Mat hl, hs, hc;
  const int nh = cv::connectedComponentsWithStats(holes, hl, hs, hc, 8, CV_32S);
  std::vector<std::pair<int, int>> by_area;  // (area, label)
  for (int i = 1; i < nh; ++i) by_area.emplace_back(hs.at<int>(i, cv::CC_STAT_AREA), i);
  std::sort(by_area.rbegin(), by_area.rend());
  if (by_area.size() < 3 || by_area[2].first < 12) {
    *reason = "fewer than three crosses on the plate";
    return false;
  }
  if (by_area[0].first > 3 * by_area[2].first) {
    *reason = "the three largest dark regions differ too much in size";
    return false;
  }
  // Plate level: median grey of the plate.
  std::vector<std::uint8_t> plate_values;
  for (int y = 0; y < img.rows; y += 2) {
    for (int x = 0; x < img.cols; x += 2) {
      if (plate_mask.at<std::uint8_t>(y, x)) plate_values.push_back(img.at<std::uint8_t>(y, x));
    }
  }
  std::nth_element(plate_values.begin(), plate_values.begin() + plate_values.size() / 2,
                   plate_values.end());
  const double white = plate_values[plate_values.size() / 2];
  std::array<Vec2, 3> found;
  for (int k = 0; k < 3; ++k) {
    const int label = by_area[k].second;
    const int x0 = std::max(0, hs.at<int>(label, cv::CC_STAT_LEFT) - 2);
    const int y0 = std::max(0, hs.at<int>(label, cv::CC_STAT_TOP) - 2);
    const int x1 = std::min(img.cols - 1, x0 + hs.at<int>(label, cv::CC_STAT_WIDTH) + 4);
    const int y1 = std::min(img.rows - 1, y0 + hs.at<int>(label, cv::CC_STAT_HEIGHT) + 4);
    double sw = 0, sx = 0, sy = 0;
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        if (!filled.at<std::uint8_t>(y, x)) continue;
        const double w = std::max(0.0, white - img.at<std::uint8_t>(y, x));
        sw += w, sx += w * x, sy += w * y;
      }
    }
    if (sw <= 0) {
      *reason = "empty cross";
      return false;
    }
    found[k] = Vec2(sx / sw, sy / sw);
  }
  std::sort(found.begin(), found.end(), [](const Vec2& a, const Vec2& b) { return a.x() < b.x(); });
  // Collinear and roughly equally spaced (perspective changes the spacing a little).
  const Vec2 ac = found[2] - found[0];
  const double off_line =
      std::abs(ac.x() * (found[1] - found[0]).y() - ac.y() * (found[1] - found[0]).x()) / ac.norm();
  if (off_line > 0.05 * ac.norm()) {
    *reason = "the three crosses are not aligned";
    return false;
  }
  *pixels = found;
  return true;
}

SyntheticCrossDetector::SyntheticCrossDetector(TruthPixels truth, double sigma_px,
                                               std::uint64_t seed)
    : truth_(std::move(truth)), sigma_px_(sigma_px), rng_(seed) {}

bool SyntheticCrossDetector::Detect(const StereoFrame&, Side side, std::array<Vec2, 3>* pixels,
                                    std::string* reason) {
  const auto px = truth_(side);
  if (!px) {
    *reason = "crosses not in view";
    return false;
  }
  for (int k = 0; k < 3; ++k) {
    const double nx = StandardNormal(rng_), ny = StandardNormal(rng_);
    (*pixels)[k] = (*px)[k] + sigma_px_ * Vec2(nx, ny);
  }
  return true;
}

// ---------------------------------------------------------------------------------------
std::optional<double> DistanceToCentralCross(const std::array<Vec3, 3>& rays, double spacing_m) {
  // a rA + c rC - 2 b rB = 0: the null vector of [rA rC -2 rB].
  Mat3 A;
  A.col(0) = rays[0];
  A.col(1) = rays[2];
  A.col(2) = -2.0 * rays[1];
  const Eigen::JacobiSVD<Mat3> svd(A, Eigen::ComputeFullV);
  Vec3 v = svd.matrixV().col(2);
  if (v.z() < 0) v = -v;
  if (!(v.x() > 0 && v.y() > 0 && v.z() > 0)) return std::nullopt;
  const Vec3 pa = v.x() * rays[0], pc = v.y() * rays[2];
  const double scale = 2.0 * spacing_m / (pc - pa).norm();
  if (!std::isfinite(scale)) return std::nullopt;
  return scale * v.z() * rays[1].norm();
}

// ---------------------------------------------------------------------------------------
HardStopSummary CalibratePanTiltZeros(HeadDriver& head) {
  HardStopSummary s;
  for (int j = 0; j < 2; ++j) {
    for (int d = 0; d < 2; ++d) {
      const HeadStatus hs = head.SeekHardStop(j, d == 0 ? -1 : 1, &s.stops[j][d]);
      if (hs != HeadStatus::kOk) {
        s.message = std::string(j == 0 ? "pan" : "tilt") + " hard stop: " + HeadStatusName(hs);
        return s;
      }
    }
    s.joint_zero[j] = 0.5 * (s.stops[j][0] + s.stops[j][1]);
  }
  JointVector target = head.ReadEncoders();
  target[kPan] = s.joint_zero[kPan];
  target[kTilt] = s.joint_zero[kTilt];
  for (int j = 2; j < 4; ++j) {
    target[j] = std::clamp(target[j], head.spec().min_rad[j], head.spec().max_rad[j]);
  }
  const HeadStatus hs = head.MoveTo(target);
  if (hs != HeadStatus::kOk) {
    s.message = std::string("move to the pan/tilt zero: ") + HeadStatusName(hs);
    return s;
  }
  s.ok = true;
  return s;
}

void VergenceCalibrationOptions::Validate() const {
  VERGE_THROW_IF(!(cross_spacing_m > 0 && cross_spacing_m < 10),
                 "VergenceCalibrationOptions.cross_spacing_m must be in (0, 10) m");
  VERGE_THROW_IF(!(plate_distance_guess_m > 0.1 && plate_distance_guess_m < 20),
                 "VergenceCalibrationOptions.plate_distance_guess_m must be in (0.1, 20) m");
  VERGE_THROW_IF(max_centring_iterations < 1,
                 "VergenceCalibrationOptions.max_centring_iterations must be >= 1");
  VERGE_THROW_IF(equalise_iterations < 0,
                 "VergenceCalibrationOptions.equalise_iterations must be >= 0");
  VERGE_THROW_IF(averaging_frames < 1 || averaging_frames > 1000,
                 "VergenceCalibrationOptions.averaging_frames must be in [1, 1000]");
  VERGE_THROW_IF(!(equal_tolerance_m > 0),
                 "VergenceCalibrationOptions.equal_tolerance_m must be > 0");
  VERGE_THROW_IF(!(plate_search_step_rad > 0 && plate_search_step_rad <= 0.2),
                 "VergenceCalibrationOptions.plate_search_step_rad must be in (0, 0.2] rad");
  VERGE_THROW_IF(plate_search_steps < 0 || plate_search_steps > 20,
                 "VergenceCalibrationOptions.plate_search_steps must be in [0, 20]");
}

namespace {

struct CrossView {
  std::array<Vec2, 3> left, right;
  JointVector encoders;
};

// Grabs and detects the crosses in both images. *head_failed (when given): the grab failed,
// as opposed to a camera not seeing the crosses.
bool ObserveCrosses(HeadDriver& head, CrossDetector& detector, CrossView* view, int* frames,
                    std::string* message, bool* head_failed = nullptr) {
  StereoFrame frame;
  const HeadStatus hs = head.Grab(&frame);
  ++*frames;
  if (head_failed) *head_failed = hs != HeadStatus::kOk;
  if (hs != HeadStatus::kOk) {
    *message = std::string("grab: ") + HeadStatusName(hs);
    return false;
  }
  std::string reason;
  if (!detector.Detect(frame, Side::kLeft, &view->left, &reason)) {
    *message = "left camera: " + reason;
    return false;
  }
  if (!detector.Detect(frame, Side::kRight, &view->right, &reason)) {
    *message = "right camera: " + reason;
    return false;
  }
  view->encoders = frame.encoders;
  return true;
}

// VergenceCalibrationOptions::plate_search_*: each camera that does not see three crosses
// turns its vergence by hint, then hint +1, -1, +2, -2, ... steps from where it is (within
// the joint's range) until it does, and then one step more the same way. hint (left, right
// vergence, rad) undoes a pan step: the gaze of the left camera is pan - verge_left, of the right
// one pan + verge_right. False with the reason when a camera never sees three crosses or the head
// fails.
bool SearchCrossesByVergence(HeadDriver& head, CrossDetector& detector,
                             const VergenceCalibrationOptions& o, const Vec2& hint, int* frames,
                             std::string* message) {
  const HeadSpec& spec = head.spec();
  for (Side side : {Side::kLeft, Side::kRight}) {
    const int joint = side == Side::kLeft ? kVergeLeft : kVergeRight;
    const char* name = side == Side::kLeft ? "left" : "right";
    const JointVector start = head.ReadEncoders();
    auto move = [&](const JointVector& target) {
      const HeadStatus hs = head.MoveTo(target);
      if (hs != HeadStatus::kOk)
        *message = std::string(name) + " vergence search move: " + HeadStatusName(hs);
      return hs == HeadStatus::kOk;
    };
    std::string reason;
    bool seen = false;
    for (int k = 0; k <= 2 * o.plate_search_steps && !seen; ++k) {
      const int m = (k + 1) / 2 * (k % 2 == 1 ? 1 : -1);
      JointVector target = start;
      target[joint] += hint[side == Side::kLeft ? 0 : 1] + m * o.plate_search_step_rad;
      if (target[joint] < spec.min_rad[joint] || target[joint] > spec.max_rad[joint]) continue;
      if (target != start && !move(target)) return false;
      StereoFrame frame;
      const HeadStatus hs = head.Grab(&frame);
      ++*frames;
      if (hs != HeadStatus::kOk) {
        *message = std::string("grab: ") + HeadStatusName(hs);
        return false;
      }
      std::array<Vec2, 3> px;
      seen = detector.Detect(frame, side, &px, &reason);
      if (seen && m != 0) {
        // The first setting that shows three crosses has one at the border: one step more
        // the same way brings it well into view (the plate spans less than the image).
        target[joint] += (m > 0 ? 1 : -1) * o.plate_search_step_rad;
        if (target[joint] >= spec.min_rad[joint] && target[joint] <= spec.max_rad[joint] &&
            !move(target))
          return false;
      }
    }
    if (!seen) {
      std::ostringstream os;
      os << name << " camera: " << reason << " (vergence searched over +-"
         << RadToDeg(o.plate_search_steps * o.plate_search_step_rad) << " deg)";
      *message = os.str();
      return false;
    }
  }
  return true;
}

// Closed loop on each vergence joint until the central cross sits on the principal point's
// column of its camera (x only: the plate is on the cameras' horizontal plane). A first
// observation that misses a cross starts SearchCrossesByVergence once, from `hint`.
bool CentreCentralCross(HeadDriver& head, CrossDetector& detector, const HeadCalibration& c,
                        const VergenceCalibrationOptions& o, const Vec2& hint, CrossView* view,
                        int* frames, std::string* message) {
  const HeadKinematics k(c.geometry);
  const HeadSpec& spec = head.spec();
  bool searched = false;
  for (int it = 0; it <= o.max_centring_iterations; ++it) {
    bool head_failed = false;
    if (!ObserveCrosses(head, detector, view, frames, message, &head_failed)) {
      if (head_failed || searched || o.plate_search_steps == 0) return false;
      searched = true;
      if (!SearchCrossesByVergence(head, detector, o, hint, frames, message)) return false;
      if (!ObserveCrosses(head, detector, view, frames, message)) return false;
    }
    // d x / d verge from the model at the current angles for a point 1 m ahead; only its
    // sign and rough size matter, the loop closes on the image.
    const JointVector q = k.TrueFromEncoder(view->encoders);
    Eigen::Matrix4d J;
    const Pose3 head_T_left = k.HeadTCamera(q, Side::kLeft);
    k.Residual(q, head_T_left * Vec3(0, 0, 1.0), &J, nullptr);
    const double gl = c.left.fx * J(0, kVergeLeft), gr = c.right.fx * J(2, kVergeRight);
    const double dl = -(view->left[1].x() - c.left.cx) / gl;
    const double dr = -(view->right[1].x() - c.right.cx) / gr;
    const double nl = std::round(dl / spec.resolution_rad[kVergeLeft]);
    const double nr = std::round(dr / spec.resolution_rad[kVergeRight]);
    if (nl == 0 && nr == 0) return true;
    if (it == o.max_centring_iterations) break;
    JointVector target = view->encoders;
    target[kVergeLeft] += nl * spec.resolution_rad[kVergeLeft];
    target[kVergeRight] += nr * spec.resolution_rad[kVergeRight];
    const HeadStatus hs = head.MoveTo(target);
    if (hs != HeadStatus::kOk) {
      *message = std::string("vergence centring move: ") + HeadStatusName(hs);
      return false;
    }
  }
  *message = "the vergence centring did not converge";
  return false;
}

std::array<Vec3, 3> Rays(const CameraIntrinsics& cam, const std::array<Vec2, 3>& px) {
  return {cam.RayFromPixel(px[0]), cam.RayFromPixel(px[1]), cam.RayFromPixel(px[2])};
}

}  // namespace

VergenceCalibrationSummary CalibrateVergenceZeros(HeadDriver& head, CrossDetector& detector,
                                                  const HeadCalibration& calibration,
                                                  const VergenceCalibrationOptions& options) {
  options.Validate();
  VergenceCalibrationSummary s;
  const HeadKinematics k(calibration.geometry);
  const HeadSpec& spec = head.spec();
  const double b = calibration.geometry.baseline_m;
  // Pan = tilt = 0, vergence on a point at the guessed plate distance.
  const double v0 = std::atan2(0.5 * b, options.plate_distance_guess_m);
  JointVector target = k.EncoderFromTrue(JointVector(0, 0, v0, v0));
  HeadStatus hs = head.MoveTo(target);
  if (hs != HeadStatus::kOk) {
    s.message = std::string("move to the start: ") + HeadStatusName(hs);
    return s;
  }
  CrossView view;
  double dl = 0, dr = 0;
  Vec2 search_hint = Vec2::Zero();  // the vergences that undo the last pan step
  for (int round = 0;; ++round) {
    if (!CentreCentralCross(head, detector, calibration, options, search_hint, &view, &s.frames,
                            &s.message)) {
      return s;
    }
    dl = dr = 0;
    for (int f = 0; f < options.averaging_frames; ++f) {
      if (f > 0 && !ObserveCrosses(head, detector, &view, &s.frames, &s.message)) return s;
      const auto ol =
          DistanceToCentralCross(Rays(calibration.left, view.left), options.cross_spacing_m);
      const auto orr =
          DistanceToCentralCross(Rays(calibration.right, view.right), options.cross_spacing_m);
      if (!ol || !orr) {
        s.message = "degenerate cross geometry (are the crosses aligned and in front?)";
        return s;
      }
      dl += *ol / options.averaging_frames;
      dr += *orr / options.averaging_frames;
    }
    options.logger.Debug("three crosses: d_left " + std::to_string(dl) + " m, d_right " +
                         std::to_string(dr) + " m");
    if (std::abs(dl - dr) < options.equal_tolerance_m || round >= options.equalise_iterations) {
      break;
    }
    // Lateral offset of the cross from the midline: d_r^2 - d_l^2 = 2 b y. Pan towards it.
    const double y = (dr * dr - dl * dl) / (2.0 * b);
    const double depth = std::sqrt(std::max(1e-6, 0.5 * (dl * dl + dr * dr) - 0.25 * b * b));
    const double dpan =
        std::round(std::atan2(y, depth) / spec.resolution_rad[kPan]) * spec.resolution_rad[kPan];
    if (dpan == 0) break;
    target = view.encoders;
    target[kPan] += dpan;
    search_hint = Vec2(dpan, -dpan);
    hs = head.MoveTo(target);
    if (hs != HeadStatus::kOk) {
      s.message = std::string("pan equalisation move: ") + HeadStatusName(hs);
      return s;
    }
  }
  // The virtual triangle: angle at each camera between the baseline and the cross.
  const double cos_l = (b * b + dl * dl - dr * dr) / (2.0 * b * dl);
  const double cos_r = (b * b + dr * dr - dl * dl) / (2.0 * b * dr);
  if (!(std::abs(cos_l) < 1 && std::abs(cos_r) < 1)) {
    s.message = "the distances do not form a triangle with the baseline";
    return s;
  }
  s.vergence_left_rad = 0.5 * kPi - std::acos(cos_l);
  s.vergence_right_rad = 0.5 * kPi - std::acos(cos_r);
  s.zero_left_rad = view.encoders[kVergeLeft] - s.vergence_left_rad;
  s.zero_right_rad = view.encoders[kVergeRight] - s.vergence_right_rad;
  s.distance_left_m = dl;
  s.distance_right_m = dr;
  s.encoders = view.encoders;
  s.ok = true;
  return s;
}

std::string HeadCalibrationSummary::BriefReport() const {
  std::ostringstream os;
  os << "head calibration " << (ok ? "OK" : "FAILED") << ": joint zeros (deg) pan "
     << RadToDeg(calibrated.geometry.joint_zero[kPan]) << ", tilt "
     << RadToDeg(calibrated.geometry.joint_zero[kTilt]) << ", verge_left "
     << RadToDeg(calibrated.geometry.joint_zero[kVergeLeft]) << ", verge_right "
     << RadToDeg(calibrated.geometry.joint_zero[kVergeRight]) << "; cross distances "
     << vergence.distance_left_m << " / " << vergence.distance_right_m << " m; " << vergence.frames
     << " frames, " << head_time_s << " s head time";
  if (mounts.views > 0 || !mounts.message.empty()) os << "; " << mounts.BriefReport();
  if (!message.empty()) os << "; " << message;
  return os.str();
}

HeadCalibrationSummary CalibrateHead(HeadDriver& head, CrossDetector& detector,
                                     const HeadCalibration& nominal,
                                     const VergenceCalibrationOptions& options) {
  options.Validate();
  HeadCalibrationSummary s;
  const double t0 = head.HeadTime();
  s.calibrated = nominal;
  s.hard_stops = CalibratePanTiltZeros(head);
  if (!s.hard_stops.ok) {
    s.message = s.hard_stops.message;
    s.head_time_s = head.HeadTime() - t0;
    return s;
  }
  HeadCalibration with_pan_tilt = nominal;
  with_pan_tilt.geometry.joint_zero[kPan] = s.hard_stops.joint_zero[kPan];
  with_pan_tilt.geometry.joint_zero[kTilt] = s.hard_stops.joint_zero[kTilt];
  s.vergence = CalibrateVergenceZeros(head, detector, with_pan_tilt, options);
  s.head_time_s = head.HeadTime() - t0;
  s.calibrated = with_pan_tilt;
  if (!s.vergence.ok) {
    s.message = "vergence calibration: " + s.vergence.message;
    return s;
  }
  s.calibrated.geometry.joint_zero[kVergeLeft] = s.vergence.zero_left_rad;
  s.calibrated.geometry.joint_zero[kVergeRight] = s.vergence.zero_right_rad;
  s.calibrated.geometry.left_mount_ypr.x() = 0.0;  // absorbed into the vergence zeros
  s.calibrated.geometry.right_mount_ypr.x() = 0.0;
  s.ok = true;
  return s;
}

// ---------------------------------------------------------------------------------------
namespace {

// The head file's "error_covariance": {"parameters": CalibrationErrorNames(), "rows":
// kCalibrationErrorSize rows of as many numbers}; CheckErrorCovariance must accept it.
Eigen::MatrixXd ReadErrorCovariance(const JsonReader& e) {
  e.RejectUnknownKeys({"parameters", "rows", "comment"});
  const Json& names = e.Array("parameters");
  const std::vector<std::string>& expected = CalibrationErrorNames();
  if (names.size() != expected.size()) {
    e.Fail("parameters", "must list the " + std::to_string(expected.size()) +
                             " calibration error parameters, lists " +
                             std::to_string(names.size()));
  }
  for (size_t i = 0; i < expected.size(); ++i) {
    if (!names[i].is_string() || names[i].get<std::string>() != expected[i]) {
      e.Fail("parameters", "entry " + std::to_string(i) + " must be \"" + expected[i] + "\"");
    }
  }
  const Json& rows = e.Array("rows");
  const int n = kCalibrationErrorSize;
  if (static_cast<int>(rows.size()) != n) {
    e.Fail("rows", "must have " + std::to_string(n) + " rows, has " + std::to_string(rows.size()));
  }
  Eigen::MatrixXd c(n, n);
  for (int r = 0; r < n; ++r) {
    if (!rows[r].is_array() || static_cast<int>(rows[r].size()) != n) {
      e.Fail("rows",
             "row " + std::to_string(r) + " must be an array of " + std::to_string(n) + " numbers");
    }
    for (int k = 0; k < n; ++k) {
      if (!rows[r][k].is_number()) {
        e.Fail("rows",
               "row " + std::to_string(r) + ", entry " + std::to_string(k) + " is not a number");
      }
      c(r, k) = rows[r][k].get<double>();
    }
  }
  const std::string wrong = CheckErrorCovariance(c);
  if (!wrong.empty()) e.Fail("rows", "the covariance " + wrong);
  return c;
}

}  // namespace

void WriteHeadCalibration(const std::string& path, const HeadCalibration& c,
                          const std::string& left_yaml, const std::string& right_yaml) {
  const HeadGeometry& g = c.geometry;
  Json j;
  j["format"] = "verge-head-calibration";
  j["version"] = 1;
  j["baseline_m"] = g.baseline_m;
  j["tilt_axis_height_m"] = g.tilt_axis_height_m;
  j["camera_forward_m"] = g.camera_forward_m;
  j["camera_up_m"] = g.camera_up_m;
  j["joint_zero_deg"] = {RadToDeg(g.joint_zero[0]), RadToDeg(g.joint_zero[1]),
                         RadToDeg(g.joint_zero[2]), RadToDeg(g.joint_zero[3])};
  j["left_mount_ypr_deg"] = {RadToDeg(g.left_mount_ypr[0]), RadToDeg(g.left_mount_ypr[1]),
                             RadToDeg(g.left_mount_ypr[2])};
  j["right_mount_ypr_deg"] = {RadToDeg(g.right_mount_ypr[0]), RadToDeg(g.right_mount_ypr[1]),
                              RadToDeg(g.right_mount_ypr[2])};
  j["left_mount_offset_m"] = {g.left_mount_offset_m.x(), g.left_mount_offset_m.y(),
                              g.left_mount_offset_m.z()};
  j["right_mount_offset_m"] = {g.right_mount_offset_m.x(), g.right_mount_offset_m.y(),
                               g.right_mount_offset_m.z()};
  if (c.vergence_zero_sigma_rad.maxCoeff() > 0) {
    j["vergence_zero_sigma_deg"] = {RadToDeg(c.vergence_zero_sigma_rad[0]),
                                    RadToDeg(c.vergence_zero_sigma_rad[1])};
  }
  if (c.error_covariance.size() > 0) {
    Json e;
    e["comment"] =
        "covariance of the calibration's remaining error (SI units: rad, m, px, fraction), "
        "from the mount calibration";
    e["parameters"] = CalibrationErrorNames();
    Json rows = Json::array();
    for (int r = 0; r < c.error_covariance.rows(); ++r) {
      std::vector<double> row(c.error_covariance.cols());
      for (int k = 0; k < c.error_covariance.cols(); ++k) row[k] = c.error_covariance(r, k);
      rows.push_back(row);
    }
    e["rows"] = rows;
    j["error_covariance"] = e;
  }
  j["robot_T_head"] = PoseToJson(c.robot_T_head);
  j["left_camera"] = left_yaml;
  j["right_camera"] = right_yaml;
  WriteJsonFile(path, j);
}

HeadCalibration ReadHeadCalibration(const std::string& path) {
  const Json j = ReadJsonFile(path);
  const JsonReader r(j, path);
  r.RejectUnknownKeys({"format", "version", "baseline_m", "tilt_axis_height_m", "camera_forward_m",
                       "camera_up_m", "joint_zero_deg", "left_mount_ypr_deg", "right_mount_ypr_deg",
                       "left_mount_offset_m", "right_mount_offset_m", "vergence_zero_sigma_deg",
                       "error_covariance", "robot_T_head", "left_camera", "right_camera",
                       "comment"});
  if (r.String("format") != "verge-head-calibration") {
    r.Fail("format", "must be \"verge-head-calibration\"");
  }
  if (r.Integer("version") != 1) r.Fail("version", "must be 1");
  HeadCalibration c;
  HeadGeometry& g = c.geometry;
  g.baseline_m = r.Number("baseline_m");
  if (!(g.baseline_m > 0.01 && g.baseline_m < 10)) r.Fail("baseline_m", "must be in (0.01, 10) m");
  g.tilt_axis_height_m = r.Number("tilt_axis_height_m");
  g.camera_forward_m = r.Number("camera_forward_m");
  g.camera_up_m = r.Number("camera_up_m");
  const std::vector<double> z = r.Numbers("joint_zero_deg", 4);
  for (int i = 0; i < 4; ++i) {
    if (std::abs(z[i]) > 90) r.Fail("joint_zero_deg", "zeros must be within +-90 deg");
    g.joint_zero[i] = DegToRad(z[i]);
  }
  const Vec3 l = r.Vector3("left_mount_ypr_deg", Vec3::Zero());
  const Vec3 rr = r.Vector3("right_mount_ypr_deg", Vec3::Zero());
  for (int i = 0; i < 3; ++i) {
    g.left_mount_ypr[i] = DegToRad(l[i]);
    g.right_mount_ypr[i] = DegToRad(rr[i]);
  }
  g.left_mount_offset_m = r.Vector3("left_mount_offset_m", Vec3::Zero());
  g.right_mount_offset_m = r.Vector3("right_mount_offset_m", Vec3::Zero());
  for (const char* key : {"left_mount_offset_m", "right_mount_offset_m"}) {
    const Vec3& off =
        std::string(key) == "left_mount_offset_m" ? g.left_mount_offset_m : g.right_mount_offset_m;
    if (!(off.cwiseAbs().maxCoeff() < 0.1)) r.Fail(key, "offsets must be within +-0.1 m");
  }
  if (r.Has("vergence_zero_sigma_deg")) {
    const std::vector<double> zs = r.Numbers("vergence_zero_sigma_deg", 2);
    for (int i = 0; i < 2; ++i) {
      if (!(zs[i] >= 0 && zs[i] < 10)) {
        r.Fail("vergence_zero_sigma_deg", "sigmas must be in [0, 10) deg");
      }
      c.vergence_zero_sigma_rad[i] = DegToRad(zs[i]);
    }
  }
  if (r.Has("error_covariance"))
    c.error_covariance = ReadErrorCovariance(r.Object("error_covariance"));
  c.robot_T_head = r.Pose("robot_T_head", Pose3::Identity());
  c.left = ReadCameraYaml(ResolveRelativePath(r.String("left_camera"), path));
  c.right = ReadCameraYaml(ResolveRelativePath(r.String("right_camera"), path));
  return c;
}

}  // namespace verge::measurement
