#include "verge/simulation/geometric_measurer.hpp"

#include <cmath>
#include <limits>

#include "verge/common/error.hpp"
#include "verge/common/random.hpp"
#include "verge/localization/noise_model.hpp"

namespace verge::simulation {

using localization::BearingCovariance;
using localization::JunctionMap;
using localization::JunctionMeasurement;
using localization::MapJunction;
using localization::MeasureStatus;
using localization::Method;
using localization::MethodName;
using localization::PoseMeasurement;
using measurement::HeadKinematics;
using measurement::JointVector;
using measurement::Side;

void GeometricMeasurerOptions::Validate() const {
  VERGE_THROW_IF(
      method != Method::kVerging && method != Method::kPhotogrammetry,
      "GeometricMeasurerOptions.method is not a Method (" << static_cast<int>(method) << ")");
  VERGE_THROW_IF(!(centring_sigma_px > 0) || !(detection_sigma_px > 0),
                 "GeometricMeasurerOptions: noise sigmas must be positive");
  VERGE_THROW_IF(window_half_size_px < 1, "GeometricMeasurerOptions.window_half_size_px < 1");
  VERGE_THROW_IF(
      !(miss_probability >= 0.0 && miss_probability < 1.0),
      "GeometricMeasurerOptions.miss_probability must be in [0, 1), is " << miss_probability);
  VERGE_THROW_IF(!(spurious_probability >= 0.0 && spurious_probability < 1.0),
                 "GeometricMeasurerOptions.spurious_probability must be in [0, 1), is "
                     << spurious_probability);
  VERGE_THROW_IF(!(line_angle_sigma_rad >= 0) || !(line_angle_sigma_rad < 0.5),
                 "GeometricMeasurerOptions.line_angle_sigma_rad must be in [0, 0.5) rad, is "
                     << line_angle_sigma_rad);
  VERGE_THROW_IF(!(min_line_view_angle_rad >= 0) || !(min_line_view_angle_rad < 1.5),
                 "GeometricMeasurerOptions.min_line_view_angle_rad must be in [0, 1.5) rad, is "
                     << min_line_view_angle_rad);
  VERGE_THROW_IF(frames_per_fixation < 1, "GeometricMeasurerOptions.frames_per_fixation < 1");
  VERGE_THROW_IF(!(settle_time_s >= 0), "GeometricMeasurerOptions.settle_time_s < 0");
}

struct GeometricMeasurer::Impl {
  std::shared_ptr<const JunctionMap> map;
  measurement::HeadCalibration truth, nominal;
  HeadKinematics truth_kin, nominal_kin;
  measurement::HeadSpec spec;
  GeometricMeasurerOptions options;
  Rng rng;
  Rng line_rng;  // step 5's draws only
  Pose3 world_T_robot = Pose3::Identity();
  JointVector encoders = JointVector::Zero();
  double head_time = 0.0;

  Impl(std::shared_ptr<const JunctionMap> m, measurement::HeadCalibration t,
       measurement::HeadCalibration n, measurement::HeadSpec s, GeometricMeasurerOptions o)
      : map(std::move(m)),
        truth(std::move(t)),
        nominal(std::move(n)),
        truth_kin(truth.geometry),
        nominal_kin(nominal.geometry),
        spec(std::move(s)),
        options(std::move(o)),
        rng(options.seed),
        line_rng(DeriveSeed(options.seed, 0x4c696e65)) {
    encoders = truth_kin.EncoderFromTrue(JointVector::Zero());
    for (int i = 0; i < 4; ++i) encoders[i] = Quantise(encoders[i], i);
  }

  double Quantise(double value, int joint) const {
    const double r = spec.resolution_rad[joint];
    return r > 0 ? std::round(value / r) * r : value;
  }
  JointVector Quantise(const JointVector& v) const {
    JointVector out;
    for (int i = 0; i < 4; ++i) out[i] = Quantise(v[i], i);
    return out;
  }
  bool InRange(const JointVector& e) const {
    for (int i = 0; i < 4; ++i)
      if (e[i] < spec.min_rad[i] || e[i] > spec.max_rad[i]) return false;
    return true;
  }
  void MoveTo(const JointVector& target) {
    head_time += spec.MotionTime(encoders, target) + options.settle_time_s;
    encoders = target;
  }
  // Step 5 (geometric_measurer.hpp).
  void AddLines(const MapJunction& j, const Pose3& head_T_world, const JointVector& q_true,
                const Vec3& p_in_head, JunctionMeasurement* out) {
    const Vec3 centre[2] = {truth_kin.HeadTCamera(q_true, Side::kLeft).translation(),
                            truth_kin.HeadTCamera(q_true, Side::kRight).translation()};
    const double min_sin = std::sin(options.min_line_view_angle_rad);
    std::vector<Vec3> kept;
    for (const Vec3& b : j.branch_directions) {
      const Vec3 d = (head_T_world.linear() * b).normalized();
      bool same = false;
      for (const Vec3& k : kept) same = same || std::abs(k.dot(d)) > std::cos(0.01);
      if (same || !AllFinite(d)) continue;
      kept.push_back(d);
      localization::MeasuredLine line;
      bool seen = true;
      for (int c = 0; c < 2 && seen; ++c) {
        const Vec3 sight = (p_in_head - centre[c]).normalized();
        const Vec3 n = sight.cross(d);
        seen = n.norm() >= min_sin;
        const double e = StandardNormal(line_rng) * options.line_angle_sigma_rad;
        line.normal_in_head[c] = Eigen::AngleAxisd(e, sight) * n.normalized();
      }
      if (seen) out->lines.push_back(line);
    }
    out->line_sigma_rad = options.line_angle_sigma_rad;
  }
  Vec3 TruePoint(const MapJunction& j) const {
    return options.mis_detected.count(j.id) ? Vec3(j.p_in_world + options.mis_detection_offset_m)
                                            : j.p_in_world;
  }
};

GeometricMeasurer::GeometricMeasurer(std::shared_ptr<const JunctionMap> map,
                                     measurement::HeadCalibration truth,
                                     measurement::HeadCalibration nominal,
                                     measurement::HeadSpec spec, GeometricMeasurerOptions options) {
  options.Validate();
  VERGE_THROW_IF(!map, "GeometricMeasurer: null junction map");
  impl_ = std::make_unique<Impl>(std::move(map), std::move(truth), std::move(nominal),
                                 std::move(spec), std::move(options));
}

GeometricMeasurer::~GeometricMeasurer() = default;

void GeometricMeasurer::SetRobotPose(const Pose3& world_T_robot) {
  impl_->world_T_robot = world_T_robot;
}
Method GeometricMeasurer::method() const { return impl_->options.method; }
double GeometricMeasurer::miss_probability() const { return impl_->options.miss_probability; }
double GeometricMeasurer::spurious_probability() const {
  return impl_->options.spurious_probability;
}
JointVector GeometricMeasurer::CurrentEncoders() const { return impl_->encoders; }
double GeometricMeasurer::HeadTime() const { return impl_->head_time; }

JunctionMeasurement GeometricMeasurer::Measure(int junction_id, const Vec3& p_in_world,
                                               const Pose3& world_T_head_estimate,
                                               double search_half_size_px) {
  Impl& s = *impl_;
  const bool verging = s.options.method == Method::kVerging;
  JunctionMeasurement out;
  const double window =
      search_half_size_px > 0 ? search_half_size_px : s.options.window_half_size_px;
  const double time_before = s.head_time;
  auto done = [&](MeasureStatus status, const std::string& message) {
    out.status = status;
    out.message = message;
    out.head_time_s = s.head_time - time_before;
    return out;
  };

  // 1. Point the head where the estimate puts the junction.
  const Vec3 p_est = world_T_head_estimate.inverse() * p_in_world;
  const auto q_est = s.nominal_kin.InverseFixate(p_est);
  if (!q_est) return done(MeasureStatus::kNotFound, "cannot fixate the predicted position");
  JointVector q_cmd = *q_est;
  if (!verging) q_cmd[2] = q_cmd[3] = 0.0;  // parallel cameras for photogrammetry
  const JointVector enc_cmd = s.Quantise(s.nominal_kin.EncoderFromTrue(q_cmd));
  if (!s.InRange(enc_cmd))
    return done(MeasureStatus::kJointLimit, "predicted fixation out of range");
  s.MoveTo(enc_cmd);
  s.head_time += s.spec.frame_time_s;

  // 2. Search window (around the predicted pixel) at the true head pose.
  const Pose3 world_T_head = s.world_T_robot * s.truth.robot_T_head;
  const Pose3 head_T_world = world_T_head.inverse();
  const JointVector q_at = s.truth_kin.TrueFromEncoder(enc_cmd);
  const Vec4 predicted = s.nominal_kin.Residual(s.nominal_kin.TrueFromEncoder(enc_cmd), p_est);
  const CameraIntrinsics* cams[2] = {&s.truth.left, &s.truth.right};
  Pose3 world_T_cam[2];
  for (int c = 0; c < 2; ++c)
    world_T_cam[c] =
        world_T_head * s.truth_kin.HeadTCamera(q_at, c == 0 ? Side::kLeft : Side::kRight);
  const MapJunction* found = nullptr;
  double best = std::numeric_limits<double>::infinity();
  for (const MapJunction& j : s.map->junctions()) {
    const Vec3 p_world = s.TruePoint(j);
    const Vec3 p_head = head_T_world * p_world;
    const Vec4 r = s.truth_kin.Residual(q_at, p_head);
    bool inside = AllFinite(r);
    double dist_left = 0;
    for (int c = 0; c < 2 && inside; ++c) {
      const Vec3 p_cam = world_T_cam[c].inverse() * p_world;
      if (p_cam.z() <= 0) {
        inside = false;
        break;
      }
      const double dx = (r[2 * c] - predicted[2 * c]) * cams[c]->fx;
      const double dy = (r[2 * c + 1] - predicted[2 * c + 1]) * cams[c]->fy;
      inside = std::abs(dx) <= window && std::abs(dy) <= window;
      if (c == 0) dist_left = std::hypot(dx, dy);
    }
    if (!inside || dist_left >= best) continue;
    if (!s.map->IsVisible(world_T_cam[0].translation(), j.p_in_world) ||
        !s.map->IsVisible(world_T_cam[1].translation(), j.p_in_world))
      continue;
    best = dist_left;
    found = &j;
  }
  if (!found) return done(MeasureStatus::kNotFound, "no junction in the search window");
  const Vec3 p_true = head_T_world * s.TruePoint(*found);

  // 3. Fixate (verging) or keep still (photogrammetry); read the encoders.
  JointVector enc = enc_cmd;
  double sigma_px = s.options.detection_sigma_px;
  if (verging) {
    const auto q_fix = s.truth_kin.InverseFixate(p_true);
    if (!q_fix) return done(MeasureStatus::kNotConverged, "the loop cannot centre the junction");
    enc = s.Quantise(s.truth_kin.EncoderFromTrue(*q_fix));
    if (!s.InRange(enc)) return done(MeasureStatus::kJointLimit, "fixation out of range");
    s.MoveTo(enc);
    s.head_time += (s.options.frames_per_fixation - 1) * s.spec.frame_time_s;
    sigma_px = s.options.centring_sigma_px;
  }
  JointVector q_true = s.truth_kin.TrueFromEncoder(enc);
  for (int i = 0; i < 4; ++i) q_true[i] += Uniform(s.rng, -0.5, 0.5) * s.spec.resolution_rad[i];
  // The pixels the true cameras see (with the centring noise), read through the BELIEVED
  // intrinsics, as a detector's pixels are: a calibration error of the intrinsics reaches
  // the solver as it would on a real head.
  const Vec4 xn_true = s.truth_kin.Residual(q_true, p_true);
  Vec2 noise[2];
  for (int c = 0; c < 2; ++c) {
    noise[c].x() = StandardNormal(s.rng) * sigma_px;
    noise[c].y() = StandardNormal(s.rng) * sigma_px;
  }
  const CameraIntrinsics* believed_cams[2] = {&s.nominal.left, &s.nominal.right};
  Vec4 xn;
  for (int c = 0; c < 2; ++c) {
    const Vec2 px =
        cams[c]->PixelFromNormalized(Vec2(xn_true[2 * c], xn_true[2 * c + 1])) + noise[c];
    if (!cams[c]->InImage(px)) return done(MeasureStatus::kNotFound, "junction outside the image");
    xn.segment<2>(2 * c) = believed_cams[c]->NormalizedFromPixel(px);
  }

  // 4. The covariance the software believes in: nominal kinematics at the reading, around
  // the point the reading says it looks at.
  const JointVector q_nominal = s.nominal_kin.TrueFromEncoder(enc);
  Vec3 p_believed = p_est;
  if (verging) {
    const auto fix = s.nominal_kin.Fixate(q_nominal);
    if (fix.valid) p_believed = fix.p_in_head;
  }
  out.kind = PoseMeasurement::Kind::kBearing;
  out.bearing.junction_id = junction_id;
  out.bearing.encoders = enc;
  out.bearing.xn = xn;
  out.bearing.covariance = BearingCovariance(s.nominal_kin, q_nominal, p_believed,
                                             s.spec.resolution_rad, sigma_px / s.nominal.left.fx);
  out.bearing.method = MethodName(s.options.method);
  // As the head measurers: without the calibration's full error covariance (which the
  // solver carries itself), its vergence-zero error is one offset per fix.
  if (s.nominal.error_covariance.size() == 0 && s.nominal.vergence_zero_sigma_rad.minCoeff() > 0) {
    out.bearing.vergence_group = 0;
    out.bearing.vergence_group_sigma_rad = s.nominal.vergence_zero_sigma_rad;
  }
  out.iterations = verging ? s.options.frames_per_fixation : 1;
  s.AddLines(*found, head_T_world, q_true, p_true, &out);
  return done(MeasureStatus::kOk, "");  // a tracker cannot tell a mis-association
}

}  // namespace verge::simulation
