#include "verge/localization/head_measurers.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>

#include "verge/common/error.hpp"
#include "verge/common/units.hpp"
#include "verge/measurement/cad_detector.hpp"
#include "verge/measurement/parallel_shot.hpp"
#include "verge/measurement/photogrammetry.hpp"

namespace verge::localization {

using measurement::HeadStatus;
using measurement::JointVector;
using measurement::Side;
using measurement::VergeStatus;

void HeadMeasurerOptions::Validate() const {
  verge.Validate();
  view.Validate();
  VERGE_THROW_IF(
      !(centring_sigma_px > 0 && std::isfinite(centring_sigma_px)),
      "HeadMeasurerOptions.centring_sigma_px must be positive, is " << centring_sigma_px);
  VERGE_THROW_IF(!(miss_probability >= 0.0 && miss_probability < 1.0),
                 "HeadMeasurerOptions.miss_probability must be in [0, 1), is " << miss_probability);
  VERGE_THROW_IF(
      !(spurious_probability >= 0.0 && spurious_probability < 1.0),
      "HeadMeasurerOptions.spurious_probability must be in [0, 1), is " << spurious_probability);
}

namespace {

std::unique_ptr<measurement::JunctionDetector> DetectorFor(
    JunctionDetectorSource* source, const HeadMeasurerOptions& options,
    const std::shared_ptr<const cad::Model>& model, int junction_id, const Vec3& p_in_world,
    const Pose3& world_T_head_estimate, const measurement::HeadCalibration& believed) {
  if (source) {
    auto d = source->MakeDetector(junction_id, p_in_world, world_T_head_estimate);
    VERGE_THROW_IF(!d, "JunctionDetectorSource::MakeDetector returned no detector");
    return d;
  }
  return std::make_unique<measurement::CadJunctionDetector>(
      model, junction_id, world_T_head_estimate, believed, options.tracker, options.view);
}

// The options with the tracker's window widened to search_half_size_px (never narrowed;
// at most kMaxWindowHalfSizePx, wider than any image the head has).
constexpr double kMaxWindowHalfSizePx = 4096.0;
HeadMeasurerOptions WithWindow(const HeadMeasurerOptions& options, double search_half_size_px) {
  HeadMeasurerOptions o = options;
  if (std::isfinite(search_half_size_px) && search_half_size_px > o.tracker.window_half_size_px)
    o.tracker.window_half_size_px =
        static_cast<int>(std::ceil(std::min(search_half_size_px, kMaxWindowHalfSizePx)));
  return o;
}

MeasureStatus FromVergeStatus(VergeStatus s) {
  switch (s) {
    case VergeStatus::kConverged:
      return MeasureStatus::kOk;
    case VergeStatus::kNotConverged:
      return MeasureStatus::kNotConverged;
    case VergeStatus::kJunctionNotFound:
      return MeasureStatus::kNotFound;
    case VergeStatus::kJointLimit:
      return MeasureStatus::kJointLimit;
    case VergeStatus::kHeadFault:
      return MeasureStatus::kHeadFault;
    case VergeStatus::kNoFixation:
      return MeasureStatus::kJointLimit;
    case VergeStatus::kStereoMismatch:
      return MeasureStatus::kNotFound;
  }
  return MeasureStatus::kHeadFault;
}

}  // namespace

class HeadMeasurer::FrameKeeper : public measurement::HeadDriver {
 public:
  explicit FrameKeeper(measurement::HeadDriver& head) : head_(head) {}
  const measurement::HeadSpec& spec() const override { return head_.spec(); }
  HeadStatus MoveTo(const JointVector& target) override { return head_.MoveTo(target); }
  JointVector ReadEncoders() const override { return head_.ReadEncoders(); }
  HeadStatus Grab(measurement::StereoFrame* frame) override {
    const HeadStatus status = head_.Grab(frame);
    if (status == HeadStatus::kOk) {
      last_ = *frame;
    } else {
      last_.reset();
    }
    return status;
  }
  HeadStatus SeekHardStop(int joint, int direction, double* encoder_at_stop) override {
    last_.reset();
    return head_.SeekHardStop(joint, direction, encoder_at_stop);
  }
  double HeadTime() const override { return head_.HeadTime(); }
  void Forget() { last_.reset(); }
  // The kept frame while the encoders still read where it was grabbed.
  const measurement::StereoFrame* View() const {
    return last_ && last_->encoders == head_.ReadEncoders() ? &*last_ : nullptr;
  }

 private:
  measurement::HeadDriver& head_;
  std::optional<measurement::StereoFrame> last_;
};

HeadMeasurer::~HeadMeasurer() = default;

measurement::HeadDriver& HeadMeasurer::head() { return *keeper_; }

void HeadMeasurer::Forget() { keeper_->Forget(); }

JunctionLook HeadMeasurer::Look(int junction_id, const Vec3& p_in_world,
                                const Pose3& world_T_head_estimate, double search_half_size_px) {
  JunctionLook look;
  std::unique_ptr<measurement::JunctionDetector> detector;
  if (detectors_) {
    detector = detectors_->MakeLookDetector(junction_id, p_in_world, world_T_head_estimate);
    if (!detector) return look;
  }
  // Where the view shows the junction: both pixels with the whole search window inside
  // their image.
  const measurement::HeadKinematics kin(believed_.geometry);
  const JointVector q = kin.TrueFromEncoder(head_.ReadEncoders());
  const Vec3 p_in_head = world_T_head_estimate.inverse() * p_in_world;
  const HeadMeasurerOptions o = WithWindow(options_, search_half_size_px);
  const double margin = o.tracker.window_half_size_px;
  Vec2 pixel[2];
  for (Side side : {Side::kLeft, Side::kRight}) {
    const CameraIntrinsics& cam = side == Side::kLeft ? believed_.left : believed_.right;
    const std::optional<Vec2> px = cam.Project(kin.HeadTCamera(q, side).inverse() * p_in_head);
    if (!px || !cam.InImage(*px, margin)) return look;
    pixel[static_cast<int>(side)] = *px;
  }
  const double t0 = head_.HeadTime();
  const measurement::StereoFrame* view = keeper_->View();
  measurement::StereoFrame grabbed;
  if (!view) {
    if (keeper_->Grab(&grabbed) != HeadStatus::kOk) {
      look.head_time_s = head_.HeadTime() - t0;
      return look;
    }
    view = &grabbed;
  }
  look.head_time_s = head_.HeadTime() - t0;
  if (!detector)
    detector =
        DetectorFor(nullptr, o, model_, junction_id, p_in_world, world_T_head_estimate, believed_);
  const measurement::JointVector q_view = kin.TrueFromEncoder(view->encoders);
  look.status = LookStatus::kSeen;
  for (Side side : {Side::kLeft, Side::kRight}) {
    const measurement::PixelDetection d =
        detector->Detect(*view, side, pixel[static_cast<int>(side)], q_view);
    if (!d.found) {
      look.status = LookStatus::kNotSeen;
      look.message = std::string(side == Side::kLeft ? "left" : "right") + " camera: " + d.reason;
      break;
    }
  }
  return look;
}

HeadMeasurer::HeadMeasurer(const char* what, std::shared_ptr<const cad::Model> model,
                           measurement::HeadDriver& head, measurement::HeadCalibration believed,
                           HeadMeasurerOptions options,
                           std::shared_ptr<JunctionDetectorSource> detectors)
    : model_(std::move(model)),
      head_(head),
      believed_(std::move(believed)),
      options_(std::move(options)),
      detectors_(std::move(detectors)),
      keeper_(std::make_unique<FrameKeeper>(head)) {
  VERGE_THROW_IF(!model_, what << ": model is null");
  options_.Validate();
}

namespace {

// The lines the CAD tracker intersected in the last frame of a fixation, as the planes
// through each camera's centre and the image line (MeasuredLine, head frame, through the
// believed calibration at `encoders`). A left line is paired with the right line of the
// nearest image direction within 10 deg (at a fixation both cameras see the junction at
// their centres, its lines at nearly the same angles); unpaired lines are left out.
// line_sigma_rad: the largest Hough angle sigma of the lines kept.
void AddFixationLines(const measurement::CadJunctionDetector& detector,
                      const measurement::HeadCalibration& believed,
                      const measurement::JointVector& encoders, JunctionMeasurement* m) {
  const measurement::HeadKinematics kin(believed.geometry);
  const measurement::JointVector q = kin.TrueFromEncoder(encoders);
  const std::vector<measurement::HoughLine>& left =
      detector.last(measurement::Side::kLeft).matched_lines;
  const std::vector<measurement::HoughLine>& right =
      detector.last(measurement::Side::kRight).matched_lines;
  auto plane = [&](const measurement::HoughLine& line, measurement::Side side) {
    const CameraIntrinsics& cam = side == measurement::Side::kLeft ? believed.left : believed.right;
    const Vec2 a = cam.NormalizedFromPixel(line.end_a), b = cam.NormalizedFromPixel(line.end_b);
    const Vec3 n = Vec3(a.x(), a.y(), 1.0).cross(Vec3(b.x(), b.y(), 1.0));
    return Vec3(kin.HeadTCamera(q, side).linear() * n.normalized());
  };
  const double max_turn = std::cos(DegToRad(10));
  std::vector<bool> used(right.size(), false);
  double sigma = 0.0;
  for (const measurement::HoughLine& l : left) {
    int best = -1;
    double best_cos = max_turn;
    for (size_t k = 0; k < right.size(); ++k) {
      const double c = std::abs(l.direction.dot(right[k].direction));
      if (!used[k] && c >= best_cos) {
        best_cos = c;
        best = static_cast<int>(k);
      }
    }
    if (best < 0) continue;
    used[static_cast<size_t>(best)] = true;
    MeasuredLine line;
    line.normal_in_head[0] = plane(l, measurement::Side::kLeft);
    line.normal_in_head[1] = plane(right[static_cast<size_t>(best)], measurement::Side::kRight);
    if (!AllFinite(line.normal_in_head[0]) || !AllFinite(line.normal_in_head[1])) continue;
    m->lines.push_back(line);
    sigma = std::max({sigma, l.sigma_theta_rad, right[static_cast<size_t>(best)].sigma_theta_rad});
  }
  m->line_sigma_rad = sigma;
}

}  // namespace

JointVector HeadMeasurer::CurrentEncoders() const { return head_.ReadEncoders(); }

JunctionMeasurement HeadMeasurer::Measure(int junction_id, const Vec3& p_in_world,
                                          const Pose3& world_T_head_estimate) {
  return Measure(junction_id, p_in_world, world_T_head_estimate, 0.0);
}

std::unique_ptr<measurement::JunctionDetector> HeadMeasurer::MakeDetector(
    int junction_id, const Vec3& p_in_world, const Pose3& world_T_head_estimate,
    double search_half_size_px) const {
  return DetectorFor(detectors_.get(), WithWindow(options_, search_half_size_px), model_,
                     junction_id, p_in_world, world_T_head_estimate, believed_);
}

VergingMeasurer::VergingMeasurer(std::shared_ptr<const cad::Model> model,
                                 measurement::HeadDriver& head,
                                 measurement::HeadCalibration believed, HeadMeasurerOptions options,
                                 std::shared_ptr<JunctionDetectorSource> detectors)
    : HeadMeasurer("VergingMeasurer", std::move(model), head, std::move(believed),
                   std::move(options), std::move(detectors)) {}

JunctionMeasurement VergingMeasurer::Measure(int junction_id, const Vec3& p_in_world,
                                             const Pose3& world_T_head_estimate,
                                             double search_half_size_px) {
  Forget();
  const Vec3 p_in_head = world_T_head_estimate.inverse() * p_in_world;
  const std::unique_ptr<measurement::JunctionDetector> detector =
      MakeDetector(junction_id, p_in_world, world_T_head_estimate, search_half_size_px);
  measurement::VergeOptions vo = options_.verge;
  vo.junction_id = junction_id;
  vo.centring_sigma_px = options_.centring_sigma_px;
  last_ = measurement::Verge(head(), *detector, believed_, p_in_head, vo);
  JunctionMeasurement m;
  m.status = FromVergeStatus(last_.status);
  m.message = last_.BriefReport();
  m.kind = PoseMeasurement::Kind::kBearing;
  m.bearing = last_.observation;
  m.bearing.junction_id = junction_id;
  m.bearing.method = "verging";
  // The calibration's vergence-zero error is common to every fixation of the fix: one
  // shared offset, estimated with the pose and marginalised out of its covariance. With
  // the calibration's full error covariance the solver carries the zeros with the rest.
  if (believed_.error_covariance.size() == 0 && believed_.vergence_zero_sigma_rad.minCoeff() > 0) {
    m.bearing.vergence_group = 0;
    m.bearing.vergence_group_sigma_rad = believed_.vergence_zero_sigma_rad;
  }
  m.point = last_.point;
  m.point.junction_id = junction_id;
  m.head_time_s = last_.head_time_s;
  m.iterations = last_.iterations;
  const auto* cad_detector = dynamic_cast<const measurement::CadJunctionDetector*>(detector.get());
  if (m.status == MeasureStatus::kOk && cad_detector)
    AddFixationLines(*cad_detector, believed_, last_.encoders, &m);
  return m;
}

PhotogrammetryMeasurer::PhotogrammetryMeasurer(std::shared_ptr<const cad::Model> model,
                                               measurement::HeadDriver& head,
                                               measurement::HeadCalibration believed,
                                               HeadMeasurerOptions options,
                                               std::shared_ptr<JunctionDetectorSource> detectors)
    : HeadMeasurer("PhotogrammetryMeasurer", std::move(model), head, std::move(believed),
                   std::move(options), std::move(detectors)) {}

JunctionMeasurement PhotogrammetryMeasurer::Measure(int junction_id, const Vec3& p_in_world,
                                                    const Pose3& world_T_head_estimate,
                                                    double search_half_size_px) {
  Forget();
  JunctionMeasurement m;
  m.kind = PoseMeasurement::Kind::kBearing;
  const double t0 = head_.HeadTime();
  const measurement::HeadKinematics kin(believed_.geometry);
  const Vec3 p_in_head = world_T_head_estimate.inverse() * p_in_world;
  // Point pan and tilt at the junction, cameras parallel (true vergence zero).
  const auto q_fix = kin.InverseFixate(p_in_head);
  if (!q_fix) {
    m.status = MeasureStatus::kJointLimit;
    m.message = "the junction cannot be pointed at from the estimated head pose";
    return m;
  }
  // The vergence encoders of true vergence zero, in whole counts.
  const measurement::HeadSpec& spec = head_.spec();
  const JointVector zero_reading = kin.EncoderFromTrue(JointVector::Zero());
  Vec2 vergence;
  for (int i = 0; i < 2; ++i) {
    const int v = measurement::kVergeLeft + i;
    vergence[i] = std::round(zero_reading[v] / spec.resolution_rad[v]) * spec.resolution_rad[v];
  }
  {
    const JointVector before = head_.ReadEncoders();
    for (int i = 0; i < 2; ++i) {
      const int v = measurement::kVergeLeft + i;
      if (std::abs(before[v] - vergence[i]) > 0.5 * spec.resolution_rad[v]) {
        ++vergence_group_;  // the vergence joints move: their in-count errors are new
        break;
      }
    }
  }
  std::unique_ptr<measurement::JunctionDetector> detector;
  const measurement::ParallelShot shot = measurement::ShootParallelStereo(
      head(),
      [&]() -> measurement::JunctionDetector& {
        detector =
            MakeDetector(junction_id, p_in_world, world_T_head_estimate, search_half_size_px);
        return *detector;
      },
      believed_, p_in_head, vergence);
  if (!shot.ok()) {
    using measurement::ParallelShotStatus;
    m.head_time_s = head_.HeadTime() - t0;
    switch (shot.status) {
      case ParallelShotStatus::kMoveFailed:
        m.status = shot.head_status == HeadStatus::kJointLimit ? MeasureStatus::kJointLimit
                                                               : MeasureStatus::kHeadFault;
        m.message = std::string("move: ") + measurement::HeadStatusName(shot.head_status);
        break;
      case ParallelShotStatus::kGrabFailed:
        m.status = MeasureStatus::kHeadFault;
        m.message = std::string("grab: ") + measurement::HeadStatusName(shot.head_status);
        break;
      case ParallelShotStatus::kOutsideImage:
        m.status = MeasureStatus::kNotFound;
        m.message = "the junction is predicted outside the image with parallel cameras";
        break;
      case ParallelShotStatus::kNotFound:
        m.status = MeasureStatus::kNotFound;
        m.message =
            std::string(shot.failed_side == Side::kLeft ? "left" : "right") + ": " + shot.reason;
        break;
      default:
        m.status = MeasureStatus::kJointLimit;
        m.message = "the junction cannot be pointed at from the estimated head pose";
        break;
    }
    return m;
  }
  const JointVector& encoders = shot.encoders;
  const Vec2 pixel[2] = {shot.pixel_left, shot.pixel_right};
  const double sigma_px =
      std::max({options_.centring_sigma_px, shot.sigma_px_left, shot.sigma_px_right});
  // The vergence joints' quantisation is common to every shot of the group: it is not in
  // the shot's covariance but in the shared offset the solver estimates.
  JointVector resolution = spec.resolution_rad;
  resolution[measurement::kVergeLeft] = 0.0;
  resolution[measurement::kVergeRight] = 0.0;
  m.bearing = measurement::PhotogrammetryBearing(believed_, encoders, resolution, pixel[0],
                                                 pixel[1], sigma_px);
  m.bearing.vergence_group = vergence_group_;
  // The group's offset: the in-count quantisation, and, when the calibration's full error
  // covariance is unknown, its zero error (common to the whole fix; counted once per group,
  // a slight over-count across groups). With the full covariance the solver carries the
  // zeros as part of the calibration error, shared by every shot.
  const Eigen::Vector2d quantisation =
      Eigen::Vector2d(spec.resolution_rad[measurement::kVergeLeft],
                      spec.resolution_rad[measurement::kVergeRight]) /
      std::sqrt(12.0);
  const Eigen::Vector2d zero_sigma = believed_.error_covariance.size() == 0
                                         ? believed_.vergence_zero_sigma_rad
                                         : Eigen::Vector2d::Zero();
  m.bearing.vergence_group_sigma_rad =
      (quantisation.array().square() + zero_sigma.array().square()).sqrt();
  m.bearing.junction_id = junction_id;
  m.head_time_s = head_.HeadTime() - t0;
  // The same stereo consistency gate as the verging loop (VergeOptions).
  const double chi2 = measurement::BearingConsistencyChi2(believed_, m.bearing, p_in_head,
                                                          options_.verge.calibration_sigma_px);
  std::ostringstream os;
  os << "photogrammetry: one stereo pair, stereo chi2 " << chi2;
  m.message = os.str();
  if (options_.verge.max_consistency_chi2 > 0 && !(chi2 <= options_.verge.max_consistency_chi2)) {
    m.status = MeasureStatus::kNotFound;
    m.message =
        "STEREO_MISMATCH: the left and right detections are not one point (" + m.message + ")";
    return m;
  }
  m.status = MeasureStatus::kOk;
  return m;
}

std::unique_ptr<Localizer> MakeLocalizer(std::shared_ptr<const cad::Model> model,
                                         measurement::HeadDriver& head,
                                         const measurement::HeadCalibration& calibration,
                                         LocalizerOptions options, Method method,
                                         HeadMeasurerOptions measurer_options) {
  VERGE_THROW_IF(!model, "MakeLocalizer: model is null");
  std::shared_ptr<JunctionMeasurer> measurer;
  switch (method) {
    case Method::kVerging:
      measurer = std::make_shared<VergingMeasurer>(model, head, calibration, measurer_options);
      break;
    case Method::kPhotogrammetry:
      measurer =
          std::make_shared<PhotogrammetryMeasurer>(model, head, calibration, measurer_options);
      break;
  }
  VERGE_THROW_IF(!measurer, "MakeLocalizer: unknown method " << static_cast<int>(method));
  auto map = std::make_shared<ModelJunctionMap>(std::move(model));
  return std::make_unique<Localizer>(std::move(map), std::move(measurer), calibration, head.spec(),
                                     std::move(options));
}

}  // namespace verge::localization
