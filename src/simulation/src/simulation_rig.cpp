#include "verge/simulation/simulation_rig.hpp"

#include <cmath>

#include "verge/common/error.hpp"
#include "verge/common/units.hpp"
#include "verge/measurement/cad_detector.hpp"
#include "verge/measurement/parallel_shot.hpp"

namespace verge::simulation {

using measurement::BoardDetector;
using measurement::CadJunctionDetector;
using measurement::CalibrateCamera;
using measurement::CalibrateCameraMounts;
using measurement::CalibrateHead;
using measurement::CalibrateStereo;
using measurement::CrossDetector;
using measurement::DetectCheckerboard;
using measurement::HeadCalibration;
using measurement::HeadCalibrationSummary;
using measurement::HeadDriver;
using measurement::HeadKinematics;
using measurement::HeadStatus;
using measurement::HeadStatusName;
using measurement::ImageBoardDetector;
using measurement::ImageCrossDetector;
using measurement::JointVector;
using measurement::JunctionDetector;
using measurement::kVergeLeft;
using measurement::kVergeRight;
using measurement::MountCalibrationOptions;
using measurement::MountCalibrationSummary;
using measurement::PixelDetection;
using measurement::PlaceBoard;
using measurement::Side;
using measurement::StereoFrame;
using measurement::SyntheticBoardDetector;
using measurement::SyntheticCrossDetector;
using measurement::SyntheticDetector;
using measurement::VergenceCalibrationOptions;

namespace {

// Target frame (x right, y down, z into the plate) facing a head that looks along +x.
Mat3 FacingHead() {
  Mat3 R;
  R.col(0) = -Vec3::UnitY();
  R.col(1) = -Vec3::UnitZ();
  R.col(2) = Vec3::UnitX();
  return R;
}

}  // namespace

const char* ObserverName(Observer observer) {
  return observer == Observer::kRendered ? "rendered" : "synthetic";
}

void RigOptions::Validate() const {
  VERGE_THROW_IF(board_views < 3 || board_views > 200,
                 "RigOptions.board_views must be in [3, 200]");
  VERGE_THROW_IF(!(board_distance_m > 0.2 && board_distance_m < 5),
                 "RigOptions.board_distance_m must be in (0.2, 5) m");
  VERGE_THROW_IF(!(corner_sigma_px >= 0 && cross_sigma_px >= 0),
                 "RigOptions: noise sigmas must be >= 0");
  VERGE_THROW_IF(!(plate_distance_m > 0.3 && plate_distance_m < 5),
                 "RigOptions.plate_distance_m must be in (0.3, 5) m");
}

SimulationRig::SimulationRig(std::shared_ptr<const cad::Model> model, const Scene& scene,
                             Observer observer, std::uint64_t seed, RigOptions options,
                             std::shared_ptr<const AsBuiltWorld> world)
    : model_(std::move(model)),
      world_(std::move(world)),
      scene_(scene),
      observer_(observer),
      options_(options),
      seed_(seed),
      world_T_robot_(scene.world_T_robot),
      rng_(DeriveSeed(seed, 77)) {
  options_.Validate();
  if (observer_ == Observer::kRendered) {
    Scene s = scene_;
    s.seed = seed;
    sim_ = world_ ? std::make_unique<SimulatedHead>(world_->mesh, s)
                  : std::make_unique<SimulatedHead>(model_, s);
    sim_->SetRobotPose(world_T_robot_);
  } else {
    geo_ = std::make_unique<GeometricHead>(scene_.truth, scene_.spec, DeriveSeed(seed, 1),
                                           scene_.mechanics.hard_stop_margin_rad,
                                           scene_.mechanics.settle_time_s);
  }
}

HeadDriver& SimulationRig::head() {
  if (sim_) return *sim_;
  return *geo_;
}

void SimulationRig::SetRobotPose(const Pose3& world_T_robot) {
  world_T_robot_ = world_T_robot;
  if (sim_) sim_->SetRobotPose(world_T_robot);
  PlaceTargets(targets_in_head_);
}

Pose3 SimulationRig::WorldTHeadTrue() const { return world_T_robot_ * scene_.truth.robot_T_head; }

JointVector SimulationRig::TrueJointAngles() const {
  return sim_ ? sim_->TrueJointAngles() : geo_->true_joints();
}

void SimulationRig::PlaceTargets(const std::vector<PlanarTarget>& targets_in_head) {
  targets_in_head_ = targets_in_head;
  if (!sim_) return;
  std::vector<PlanarTarget> world = targets_in_head;
  for (PlanarTarget& t : world) t.world_T_target = WorldTHeadTrue() * t.world_T_target;
  sim_->SetTargets(world);
}

namespace {

// Where the TRUE camera of a geometric head sees the feature points of a target given in
// the head frame; nullopt when one is outside the image (with a margin).
std::optional<std::vector<Vec2>> ProjectTarget(const GeometricHead& head, const PlanarTarget& t,
                                               Side side, double margin_px) {
  const CameraIntrinsics& cam = side == Side::kLeft ? head.truth().left : head.truth().right;
  std::vector<Vec2> px;
  for (const Vec3& p : t.FeaturePoints()) {
    const auto q = head.TruePixel(t.world_T_target * p, side);
    if (!q || !cam.InImage(*q, margin_px)) return std::nullopt;
    px.push_back(*q);
  }
  return px;
}

}  // namespace

CameraCalibrationSet SimulationRig::CalibrateCameras(const HeadCalibration& believed,
                                                     const Vec2& vergence_encoders,
                                                     std::uint64_t seed) {
  CameraCalibrationSet out;
  JointVector target = believed.geometry.joint_zero;
  target[kVergeLeft] = vergence_encoders[0];
  target[kVergeRight] = vergence_encoders[1];
  if (head().MoveTo(target) != HeadStatus::kOk) {
    out.message = "cannot move to the calibration setting";
    return out;
  }
  out.encoders = head().ReadEncoders();
  Rng rng(seed);
  PlanarTarget board;
  board.kind = PlanarTarget::Kind::kCheckerboard;
  const double cam_z = believed.geometry.tilt_axis_height_m + believed.geometry.camera_up_m;
  const Vec3 centre_in_board(0.5 * (board.cols - 1) * board.square_m,
                             0.5 * (board.rows - 1) * board.square_m, 0);
  std::vector<std::vector<Vec2>> lv, rv, sl, sr;
  for (int v = 0; v < options_.board_views; ++v) {
    const Vec3 c(options_.board_distance_m + Uniform(rng, -0.12, 0.15), Uniform(rng, -0.05, 0.05),
                 cam_z + Uniform(rng, -0.04, 0.04));
    const Mat3 R = FacingHead() * RotationFromRpy(DegToRad(Uniform(rng, -25, 25)),
                                                  DegToRad(Uniform(rng, -25, 25)),
                                                  DegToRad(Uniform(rng, -10, 10)));
    board.world_T_target = Pose3::Identity();
    board.world_T_target.linear() = R;
    board.world_T_target.translation() = c - R * centre_in_board;
    PlaceTargets({board});
    StereoFrame frame;
    if (head().Grab(&frame) != HeadStatus::kOk) continue;
    std::vector<Vec2> l, r;
    bool got_l = false, got_r = false;
    if (sim_) {
      got_l = DetectCheckerboard(frame.left, board.rows, board.cols, &l);
      got_r = DetectCheckerboard(frame.right, board.rows, board.cols, &r);
    } else {
      const auto pl = ProjectTarget(*geo_, board, Side::kLeft, 8);
      const auto pr = ProjectTarget(*geo_, board, Side::kRight, 8);
      if ((got_l = pl.has_value())) l = *pl;
      if ((got_r = pr.has_value())) r = *pr;
      for (Vec2& p : l)
        p += options_.corner_sigma_px * Vec2(StandardNormal(rng), StandardNormal(rng));
      for (Vec2& p : r)
        p += options_.corner_sigma_px * Vec2(StandardNormal(rng), StandardNormal(rng));
    }
    if (got_l) lv.push_back(l);
    if (got_r) rv.push_back(r);
    if (got_l && got_r) sl.push_back(l), sr.push_back(r);
  }
  PlaceTargets({});
  std::vector<Vec3> points = board.FeaturePoints();
  const CameraIntrinsics& nl = scene_.nominal.left;
  out.left = CalibrateCamera(lv, points, nl.width, nl.height);
  out.right = CalibrateCamera(rv, points, scene_.nominal.right.width, scene_.nominal.right.height);
  if (!out.left.ok || !out.right.ok) {
    out.message = "camera calibration failed: " + out.left.message + " " + out.right.message;
    return out;
  }
  if (sl.size() < 3) {
    out.message = "fewer than 3 views of the board in both cameras";
    return out;
  }
  out.stereo = CalibrateStereo(sl, sr, points, out.left.intrinsics, out.right.intrinsics);
  out.ok = out.stereo.ok;
  if (!out.ok) out.message = out.stereo.message;
  return out;
}

HeadCalibrationSummary SimulationRig::CalibrateHead(const HeadCalibration& believed,
                                                    const VergenceCalibrationOptions& options) {
  PlanarTarget plate;
  plate.kind = PlanarTarget::Kind::kThreeCrosses;
  plate.cross_spacing_m = options.cross_spacing_m;
  const double cam_z = believed.geometry.tilt_axis_height_m + believed.geometry.camera_up_m;
  plate.world_T_target = Pose3::Identity();
  plate.world_T_target.linear() = FacingHead();
  plate.world_T_target.translation() =
      Vec3(options_.plate_distance_m, options_.plate_offset_m, cam_z);
  PlaceTargets({plate});
  std::unique_ptr<CrossDetector> det;
  if (sim_) {
    det = std::make_unique<ImageCrossDetector>();
  } else {
    det = std::make_unique<SyntheticCrossDetector>(
        [this, plate](Side side) -> std::optional<std::array<Vec2, 3>> {
          const auto px = ProjectTarget(*geo_, plate, side, 2);
          if (!px) return std::nullopt;
          return std::array<Vec2, 3>{(*px)[0], (*px)[1], (*px)[2]};
        },
        options_.cross_sigma_px, DeriveSeed(seed_, 5));
  }
  HeadCalibrationSummary s = measurement::CalibrateHead(head(), *det, believed, options);
  PlaceTargets({});
  return s;
}

MountCalibrationSummary SimulationRig::CalibrateMounts(const HeadCalibration& believed,
                                                       MountCalibrationOptions options) {
  auto board = std::make_shared<PlanarTarget>();
  board->kind = PlanarTarget::Kind::kCheckerboard;
  if (options.board_points.empty()) options.board_points = board->FeaturePoints();
  // The board a person props up in front of the head at each placement: straight ahead at
  // the cameras' height, its centre a little off the middle, turned by a few degrees.
  const double cam_z = believed.geometry.tilt_axis_height_m + believed.geometry.camera_up_m;
  const Vec3 centre_in_board(0.5 * (board->cols - 1) * board->square_m,
                             0.5 * (board->rows - 1) * board->square_m, 0);
  const PlaceBoard place = [&](int k) {
    const double turn = k % 2 == 0 ? 1.0 : -1.0;
    const Mat3 R =
        FacingHead() * RotationFromRpy(DegToRad(8 * turn), DegToRad(-12 * turn), DegToRad(3));
    board->world_T_target = Pose3::Identity();
    board->world_T_target.linear() = R;
    board->world_T_target.translation() =
        Vec3(options.board_distances_guess_m[k], 0.02 * turn, cam_z + 0.01) - R * centre_in_board;
    PlaceTargets({*board});
    return true;
  };
  std::unique_ptr<BoardDetector> det;
  if (sim_) {
    det = std::make_unique<ImageBoardDetector>(board->rows, board->cols);
  } else {
    det = std::make_unique<SyntheticBoardDetector>(
        [this, board](Side side) { return ProjectTarget(*geo_, *board, side, 8); },
        options_.corner_sigma_px, DeriveSeed(seed_, 6));
  }
  MountCalibrationSummary s = CalibrateCameraMounts(head(), *det, believed, options, place);
  PlaceTargets({});
  return s;
}

HeadCalibrationSummary SimulationRig::CalibrateHead(const HeadCalibration& believed,
                                                    const VergenceCalibrationOptions& options,
                                                    const MountCalibrationOptions& mount_options) {
  const double t0 = head().HeadTime();
  HeadCalibrationSummary s = CalibrateHead(believed, options);
  if (!s.ok) return s;
  s.mounts = CalibrateMounts(s.calibrated, mount_options);
  s.head_time_s = head().HeadTime() - t0;
  if (!s.mounts.ok) {
    s.ok = false;
    s.message = "camera mounts: " + s.mounts.message;
    return s;
  }
  s.calibrated = s.mounts.calibrated;
  return s;
}

std::unique_ptr<JunctionDetector> SimulationRig::MakeJunctionDetector(
    int junction_id, const Vec3& p_in_world, const Pose3& world_T_head_believed,
    const HeadCalibration& believed, std::uint64_t seed) {
  if (sim_) {
    return std::make_unique<CadJunctionDetector>(model_, junction_id, world_T_head_believed,
                                                 believed);
  }
  const CameraIntrinsics& cam = scene_.truth.left;
  // As built: the junction where it really is; a missing one projects nowhere.
  Vec3 p_true = p_in_world;
  bool present = true;
  if (world_) present = world_->TruePosition(junction_id, &p_true);
  return std::make_unique<SyntheticDetector>(
      [this, p_true, present](Side side) -> std::optional<Vec2> {
        if (!present) return std::nullopt;
        return geo_->TruePixel(WorldTHeadTrue().inverse() * p_true, side);
      },
      scene_.centring_noise_px, seed, cam.width, cam.height);
}

bool SimulationRig::ShootParallel(JunctionDetector& detector, const HeadCalibration& believed,
                                  const Vec3& p_in_head, const Vec2& vergence_encoders,
                                  Vec2* pixel_left, Vec2* pixel_right, JointVector* encoders,
                                  std::string* message) {
  const measurement::ParallelShot shot =
      measurement::ShootParallelStereo(head(), detector, believed, p_in_head, vergence_encoders);
  if (shot.status == measurement::ParallelShotStatus::kOk ||
      shot.status == measurement::ParallelShotStatus::kOutsideImage ||
      shot.status == measurement::ParallelShotStatus::kNotFound)
    *encoders = shot.encoders;  // a frame was grabbed
  switch (shot.status) {
    case measurement::ParallelShotStatus::kOk:
      *pixel_left = shot.pixel_left;
      *pixel_right = shot.pixel_right;
      return true;
    case measurement::ParallelShotStatus::kUnreachable:
      *message = "the point cannot be aimed at";
      return false;
    case measurement::ParallelShotStatus::kMoveFailed:
      *message = std::string("move: ") + HeadStatusName(shot.head_status);
      return false;
    case measurement::ParallelShotStatus::kGrabFailed:
      *message = "grab failed";
      return false;
    case measurement::ParallelShotStatus::kOutsideImage:
      *message = "the point is behind a camera or outside its image";
      return false;
    case measurement::ParallelShotStatus::kNotFound:
      *message = "junction not found: " + shot.reason;
      return false;
  }
  return false;
}

}  // namespace verge::simulation
