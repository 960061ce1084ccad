// Fault injection: each injected fault must give a clear status upstream, or a
// result that is still right within its own covariance; never a silently wrong point or pose.
// Measurement level: the verging loop over a FaultyHead wrapping the library's image-less
// GeometricHead, with the synthetic (truth-projecting) detector. Localiser level: a
// seeded Monte Carlo of the whole fix over the same stack, counting false accepts.
#include "verge/simulation/fault_injection.hpp"

#include <cctype>
#include <cstdio>
#include <memory>
#include <set>

#include "support/test_support.hpp"
#include "verge/common/error.hpp"
#include "verge/common/units.hpp"
#include "verge/localization/junction_map.hpp"
#include "verge/localization/localizer.hpp"
#include "verge/localization/measurer.hpp"
#include "verge/localization/pose_solver.hpp"
#include "verge/simulation/geometric_head.hpp"

namespace verge::measurement {
using namespace verge::simulation;
namespace {

// The image-less head of the library (true joints through the true calibration, encoder
// quantisation, limits, head time).
class FakeHead : public GeometricHead {
 public:
  FakeHead(HeadCalibration truth, std::uint64_t seed)
      : GeometricHead(std::move(truth), HeadSpec::EuroHead(), seed, 0.03) {}
};

// 3-sigma in 3 dimensions: P(chi2_3 <= 14.16) = 0.9973, the probability of |x| <= 3 sigma
// in one dimension. A point further than this in its own covariance is "wrong".
constexpr double kChi2_3dof_3sigma = 14.16;
// The same for a 6-DOF pose: P(chi2_6 <= 20.06) = 0.9973.
constexpr double kChi2_6dof_3sigma = 20.06;

HeadCalibration Truth() {
  HeadCalibration c;
  c.geometry.camera_forward_m = 0.02;
  c.geometry.joint_zero = JointVector(DegToRad(0.8), DegToRad(-0.4), DegToRad(0.3), DegToRad(-0.2));
  return c;
}

// The same head with its left camera knocked: mount yaw off by 2 degrees.
HeadCalibration Knocked(const HeadCalibration& c) {
  HeadCalibration k = c;
  k.geometry.left_mount_ypr.x() += DegToRad(2.0);
  return k;
}

double Mahalanobis2(const Vec3& error, const Mat3& covariance) {
  return error.dot(covariance.ldlt().solve(error));
}

// One verging measurement of p_true (head frame) over a FaultyHead, the detector looking at
// whichever fake is active (the knocked one after a knock).
struct Rig {
  HeadCalibration truth = Truth();
  FakeHead head;
  FakeHead knocked_head;
  std::unique_ptr<FaultyHead> faulty;
  Rig(std::uint64_t seed, const FaultOptions& faults)
      : head(truth, seed), knocked_head(Knocked(truth), DeriveSeed(seed, 9)) {
    faulty = std::make_unique<FaultyHead>(head, faults, &knocked_head);
  }
  const FakeHead& active() const { return faulty->knocked() ? knocked_head : head; }
  SyntheticDetector Detector(const Vec3& p_true, std::uint64_t seed) const {
    return SyntheticDetector([this, p_true](Side s) { return active().TruePixel(p_true, s); }, 0.05,
                             seed, truth.left.width, truth.left.height);
  }
};

const Vec3 kTarget(2.0, 0.3, 0.05);  // junction, head frame (2 m ahead)
const Vec3 kGuessError(0.04, -0.03, 0.02);

VergeSummary RunVerge(Rig& rig, JunctionDetector& detector) {
  return Verge(*rig.faulty, detector, rig.truth, kTarget + kGuessError, VergeOptions{});
}

// The contract at the loop's level: converged => K(q) within 3 sigma of the truth.
::testing::AssertionResult ConsistentOrFlagged(const VergeSummary& s, const Vec3& p_true) {
  if (s.status != VergeStatus::kConverged) return ::testing::AssertionSuccess();
  const double d2 = Mahalanobis2(s.p_in_head - p_true, s.covariance);
  if (d2 <= kChi2_3dof_3sigma) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure()
         << "converged with a point " << (s.p_in_head - p_true).norm() * 1e3
         << " mm from the truth, Mahalanobis^2 " << d2 << " > " << kChi2_3dof_3sigma << " ("
         << s.BriefReport() << ")";
}

TEST(FaultyHead, NoFaultIsTransparent) {
  const std::uint64_t seed = verge::test::TestSeed(101);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  Rig rig(seed, FaultOptions{});
  SyntheticDetector det = rig.Detector(kTarget, DeriveSeed(seed, 1));
  const VergeSummary s = RunVerge(rig, det);
  ASSERT_EQ(s.status, VergeStatus::kConverged) << s.BriefReport();
  EXPECT_TRUE(ConsistentOrFlagged(s, kTarget));
  EXPECT_EQ(rig.faulty->ReadEncoders(), rig.head.ReadEncoders());
  EXPECT_DOUBLE_EQ(rig.faulty->HeadTime(), rig.head.HeadTime());
}

TEST(FaultyHead, RejectsBadOptions) {
  FakeHead head(Truth(), 1);
  FaultOptions o;
  o.short_fraction = 1.5;
  EXPECT_THROW(FaultyHead(head, o), Error);
  o = FaultOptions{};
  o.knock_after_grabs = 3;  // no second head
  EXPECT_THROW(FaultyHead(head, o), Error);
  o = FaultOptions{};
  o.image_faults.push_back(ImageFault{});  // no projector
  EXPECT_THROW(FaultyHead(head, o), Error);
}

// A stuck encoder (pan, tilt, left vergence): the motor moves, the reading does not. The
// loop compares every reading with the count it commanded, so a stuck joint that had to move
// is a head fault naming it. The only other outcome allowed: the joint's corrections after the
// pointing move stayed within the loop's tolerance of 1.5 counts (verging.cpp, CheckReached),
// the stale reading is the true angle to that tolerance, and the point is within 3 sigma of
// its covariance plus that joint's 1.5 counts carried through dK/dq. A stale vergence reading
// a count off moves the point by up to 3 covariance sigmas in depth at 2 m (seed 6), which the
// reported covariance alone does not hold.
TEST(FaultyHead, StuckEncoderIsAHeadFaultNamingTheJointOrWithinACount) {
  const char* names[] = {"pan", "tilt", "verge_left"};
  for (int joint : {kPan, kTilt, kVergeLeft}) {
    const std::uint64_t seed = verge::test::TestSeed(200 + joint);
    SCOPED_TRACE(verge::test::SeedTrace(seed));
    SCOPED_TRACE(std::string("stuck joint ") + names[joint]);
    FaultOptions o;
    o.stuck_joint = joint;
    o.stuck_after_moves = 1;  // after the pointing move
    Rig rig(seed, o);
    SyntheticDetector det = rig.Detector(kTarget, DeriveSeed(seed, 1));
    const VergeSummary s = RunVerge(rig, det);
    if (s.status == VergeStatus::kHeadFault) {
      EXPECT_THAT(s.message, ::testing::HasSubstr(std::string(names[joint]) + " encoder reads"))
          << s.BriefReport();
      EXPECT_THAT(s.message, ::testing::HasSubstr("stuck encoder")) << s.BriefReport();
      continue;
    }
    ASSERT_EQ(s.status, VergeStatus::kConverged) << s.BriefReport();
    const double resolution = HeadSpec::EuroHead().resolution_rad[joint];
    EXPECT_LE(std::abs(rig.faulty->ReadEncoders()[joint] - rig.head.ReadEncoders()[joint]),
              1.5 * resolution)
        << s.BriefReport();
    const HeadKinematics kin(rig.truth.geometry);
    const Vec3 dp_dq = kin.Fixate(kin.TrueFromEncoder(s.encoders)).jacobian.col(joint);
    const Mat3 stale = dp_dq * dp_dq.transpose() * std::pow(1.5 * resolution, 2);
    const double d2 = Mahalanobis2(s.p_in_head - kTarget, s.covariance + stale);
    EXPECT_LE(d2, kChi2_3dof_3sigma) << s.BriefReport();
  }
}

// A motor that silently stops short (the encoder tells the truth): the loop compares every
// encoder with the count it commanded and reports a head fault naming the joint, rather
// than measuring from a head that is not where it was sent.
TEST(FaultyHead, SilentStopShortIsAHeadFault) {
  const std::uint64_t seed = verge::test::TestSeed(301);
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  FaultOptions o;
  o.short_joint = kPan;
  o.short_fraction = 0.5;
  Rig rig(seed, o);
  SyntheticDetector det = rig.Detector(kTarget, DeriveSeed(seed, 1));
  const VergeSummary s = RunVerge(rig, det);
  EXPECT_GT(rig.faulty->counters().moves_cut_short, 0);
  EXPECT_TRUE(ConsistentOrFlagged(s, kTarget));
  EXPECT_EQ(s.status, VergeStatus::kHeadFault) << s.BriefReport();
  EXPECT_THAT(s.message, ::testing::HasSubstr("pan encoder reads")) << s.BriefReport();
}

// The same fault reported by the driver as a timeout: a head fault upstream.
TEST(FaultyHead, StopShortWithTimeoutIsAHeadFault) {
  FaultOptions o;
  o.short_joint = kTilt;
  o.short_reports_timeout = true;
  Rig rig(verge::test::TestSeed(302), o);
  SyntheticDetector det = rig.Detector(kTarget, 2);
  const VergeSummary s = RunVerge(rig, det);
  EXPECT_EQ(s.status, VergeStatus::kHeadFault) << s.BriefReport();
  EXPECT_THAT(s.message, ::testing::HasSubstr("TIMEOUT")) << s.BriefReport();
}

TEST(FaultyHead, DroppedFramesAreAHeadFaultOrHarmless) {
  {
    FaultOptions o;
    o.drop_probability = 1.0;
    Rig rig(verge::test::TestSeed(401), o);
    SyntheticDetector det = rig.Detector(kTarget, 3);
    const VergeSummary s = RunVerge(rig, det);
    EXPECT_EQ(s.status, VergeStatus::kHeadFault) << s.BriefReport();
    EXPECT_EQ(rig.faulty->counters().frames_dropped, 1);
  }
  // Some frames dropped, over seeded runs: each run is flagged or right.
  int flagged = 0;
  for (int run = 0; run < 10; ++run) {
    const std::uint64_t seed = DeriveSeed(verge::test::TestSeed(402), run);
    SCOPED_TRACE(verge::test::SeedTrace(seed));
    FaultOptions o;
    o.seed = seed;
    o.drop_probability = 0.2;
    Rig rig(seed, o);
    SyntheticDetector det = rig.Detector(kTarget, DeriveSeed(seed, 1));
    const VergeSummary s = RunVerge(rig, det);
    EXPECT_TRUE(ConsistentOrFlagged(s, kTarget));
    if (s.status != VergeStatus::kConverged) ++flagged;
  }
  // With p = 0.2 per grab and a handful of grabs per fixation, some runs see a drop.
  EXPECT_GT(flagged, 0);
}

TEST(FaultyHead, EmptyImageIsPassedOnForTheDetectorToRefuse) {
  FaultOptions o;
  o.drop_probability = 1.0;
  o.drop_as_empty_image = true;
  FakeHead head(Truth(), 5);
  FaultyHead faulty(head, o);
  StereoFrame frame;
  EXPECT_EQ(faulty.Grab(&frame), HeadStatus::kOk);
  EXPECT_TRUE(frame.left.empty());
}

// A junction hidden by something that is not in the CAD model: the detector finds nothing.
TEST(FaultyDetector, OccludedJunctionIsNotFound) {
  Rig rig(verge::test::TestSeed(501), FaultOptions{});
  SyntheticDetector det = rig.Detector(kTarget, 4);
  DetectorFaultOptions o;
  o.miss_probability = 1.0;
  FaultyDetector hidden(det, o);
  const VergeSummary s = RunVerge(rig, hidden);
  EXPECT_EQ(s.status, VergeStatus::kJunctionNotFound) << s.BriefReport();
}

// A mis-detected junction (the tracker locks 6 px beside it in both images): the loop cannot
// tell, it converges on a point that is consistently wrong by centimetres; catching it is
// the localiser's job (its Mahalanobis gate, below).
TEST(FaultyDetector, MisDetectionMovesThePointOutOfItsCovariance) {
  Rig rig(verge::test::TestSeed(601), FaultOptions{});
  SyntheticDetector det = rig.Detector(kTarget, 5);
  DetectorFaultOptions o;
  o.offset_left_px = Vec2(6.0, 0.0);
  o.offset_right_px = Vec2(6.0, 0.0);
  FaultyDetector wrong(det, o);
  const VergeSummary s = RunVerge(rig, wrong);
  ASSERT_EQ(s.status, VergeStatus::kConverged) << s.BriefReport();
  EXPECT_GT(Mahalanobis2(s.p_in_head - kTarget, s.covariance), kChi2_3dof_3sigma);
}

TEST(FaultyHead, KnockSwitchesHeadsAtTheSameEncoders) {
  FaultOptions o;
  o.knock_after_grabs = 2;
  Rig rig(verge::test::TestSeed(701), o);
  const JointVector target(0.1, -0.05, 0.02, 0.03);
  ASSERT_EQ(rig.faulty->MoveTo(target), HeadStatus::kOk);
  StereoFrame f;
  for (int i = 0; i < 2; ++i) ASSERT_EQ(rig.faulty->Grab(&f), HeadStatus::kOk);
  EXPECT_FALSE(rig.faulty->knocked());
  const double t_before = rig.faulty->HeadTime();
  ASSERT_EQ(rig.faulty->Grab(&f), HeadStatus::kOk);
  EXPECT_TRUE(rig.faulty->knocked());
  EXPECT_EQ(rig.knocked_head.ReadEncoders(), rig.head.ReadEncoders());
  // Head time continues from the first head: one frame later, not the sync move.
  EXPECT_NEAR(rig.faulty->HeadTime() - t_before, rig.head.spec().frame_time_s, 1e-12);
}

TEST(FaultyHead, PaintsImageFaultsWhereThePointProjects) {
  // A fake two-image head: uniform 100 grey frames.
  class FlatHead : public FakeHead {
   public:
    using FakeHead::FakeHead;
    HeadStatus Grab(StereoFrame* frame) override {
      FakeHead::Grab(frame);
      frame->left = Image(640, 480, 1, 100);
      frame->right = Image(640, 480, 1, 100);
      return HeadStatus::kOk;
    }
  };
  FlatHead head(Truth(), 6);
  FaultOptions o;
  ImageFault blob;
  blob.kind = ImageFault::Kind::kBlob;
  blob.p_in_world = Vec3(1, 2, 3);
  blob.radius_px = 5;
  blob.grey = 200;
  o.image_faults = {blob};
  FaultyHead faulty(head, o, nullptr, [](Side s, const Vec3&) -> std::optional<Vec2> {
    return s == Side::kLeft ? Vec2(100, 50) : Vec2(300, 60);
  });
  StereoFrame f;
  ASSERT_EQ(faulty.Grab(&f), HeadStatus::kOk);
  EXPECT_EQ(f.left.at(100, 50), 200);
  EXPECT_EQ(f.left.at(104, 50), 200);
  EXPECT_EQ(f.left.at(106, 50), 100);  // outside the 5 px radius
  EXPECT_EQ(f.right.at(300, 60), 200);
  EXPECT_EQ(f.right.at(100, 50), 100);
  EXPECT_EQ(faulty.counters().frames_painted, 1);
}

TEST(MakeOccluderPlate, HidesThePointFromTheViewpoint) {
  const Vec3 eye(0, 0, 1), p(3, 1, 1.5);
  const cad::TriangleMesh plate = MakeOccluderPlate(eye, p, 0.5, 0.2);
  ASSERT_EQ(plate.num_triangles(), 2u);
  // The plate's centre is on the segment, its normal along it.
  Vec3 c = Vec3::Zero();
  for (const Vec3& v : plate.vertices) c += 0.25 * v;
  EXPECT_THAT(c, verge::test::IsNearVector(0.5 * (eye + p), 1e-12));
  EXPECT_NEAR(std::abs(plate.Normal(0).dot((p - eye).normalized())), 1.0, 1e-12);
  EXPECT_THROW(MakeOccluderPlate(eye, p, 1.0, 0.2), Error);
}

// ----- Localiser level: seeded Monte Carlo of whole fixes under each fault. -----

// A JunctionMeasurer that verges (measurement::Verge) over a FaultyHead on a FakeHead whose
// head frame sits at world_T_head_true; the synthetic detector sees the junction asked for
// (or, for mis-detected ids, a point offset from it; nothing for occluded ids).
class FaultyVergingMeasurer : public localization::JunctionMeasurer {
 public:
  FaultyVergingMeasurer(Rig& rig, Pose3 world_T_head_true, std::set<int> occluded,
                        std::set<int> mis_detected, std::uint64_t seed)
      : rig_(rig),
        world_T_head_true_(world_T_head_true),
        occluded_(std::move(occluded)),
        mis_detected_(std::move(mis_detected)),
        seed_(seed) {}
  localization::Method method() const override { return localization::Method::kVerging; }
  measurement::JointVector CurrentEncoders() const override { return rig_.faulty->ReadEncoders(); }
  localization::JunctionMeasurement Measure(int junction_id, const Vec3& p_in_world,
                                            const Pose3& world_T_head_estimate) override {
    using localization::MeasureStatus;
    Vec3 p_true = world_T_head_true_.inverse() * p_in_world;
    if (mis_detected_.count(junction_id)) {
      p_true += world_T_head_true_.linear().transpose() * Vec3(0.0, 0.0, 0.03);
    }
    SyntheticDetector det = rig_.Detector(p_true, DeriveSeed(seed_, ++calls_));
    DetectorFaultOptions miss;
    miss.miss_probability = occluded_.count(junction_id) ? 1.0 : 0.0;
    FaultyDetector detector(det, miss);
    VergeOptions o;
    o.junction_id = junction_id;
    const double t0 = rig_.faulty->HeadTime();
    const VergeSummary v =
        Verge(*rig_.faulty, detector, rig_.truth, world_T_head_estimate.inverse() * p_in_world, o);
    localization::JunctionMeasurement m;
    m.head_time_s = rig_.faulty->HeadTime() - t0;
    m.iterations = v.iterations;
    m.message = v.message;
    switch (v.status) {
      case VergeStatus::kConverged:
        m.status = MeasureStatus::kOk;
        m.kind = localization::PoseMeasurement::Kind::kBearing;
        m.bearing = v.observation;
        break;
      case VergeStatus::kJointLimit:
        m.status = MeasureStatus::kJointLimit;
        break;
      case VergeStatus::kNotConverged:
        m.status = MeasureStatus::kNotConverged;
        break;
      case VergeStatus::kHeadFault:
        m.status = MeasureStatus::kHeadFault;
        break;
      default:
        m.status = MeasureStatus::kNotFound;
    }
    return m;
  }

 private:
  Rig& rig_;
  Pose3 world_T_head_true_;
  std::set<int> occluded_, mis_detected_;
  std::uint64_t seed_;
  std::uint64_t calls_ = 0;
};

// Junctions on the walls of a 3 m x 4 m x 2.5 m cell (the mockup's size), a grid on each
// of the four walls and the ceiling, with branch directions along the grid.
std::shared_ptr<localization::JunctionMap> CellJunctions() {
  std::vector<localization::MapJunction> js;
  int id = 0;
  auto add = [&](const Vec3& p, const Vec3& a, const Vec3& b) {
    localization::MapJunction j;
    j.id = id++;
    j.p_in_world = p;
    j.branch_directions = {a, -a, b, -b};
    js.push_back(j);
  };
  for (double z : {0.5, 1.2, 1.9}) {
    for (double y : {-1.2, -0.4, 0.4, 1.2}) {
      add(Vec3(1.5, y, z), Vec3::UnitY(), Vec3::UnitZ());
      add(Vec3(-1.5, y, z), Vec3::UnitY(), Vec3::UnitZ());
    }
    for (double x : {-0.8, 0.0, 0.8}) {
      add(Vec3(x, 2.0, z), Vec3::UnitX(), Vec3::UnitZ());
      add(Vec3(x, -2.0, z), Vec3::UnitX(), Vec3::UnitZ());
    }
  }
  return std::make_shared<localization::FreeSpaceJunctionMap>(js);
}

enum class Fault {
  kNone,
  kStuckPan,
  kShortSilent,
  kShortTimeout,
  kDrops,
  kOccluded,
  kMisDetected,
  kKnock
};
const char* FaultName(Fault f) {
  switch (f) {
    case Fault::kNone:
      return "none";
    case Fault::kStuckPan:
      return "stuck pan encoder";
    case Fault::kShortSilent:
      return "tilt stops short (silent)";
    case Fault::kShortTimeout:
      return "tilt stops short (timeout)";
    case Fault::kDrops:
      return "dropped frames p=0.1";
    case Fault::kOccluded:
      return "3 junctions occluded";
    case Fault::kMisDetected:
      return "2 junctions mis-detected (3 cm)";
    case Fault::kKnock:
      return "left camera knocked 2 deg";
  }
  return "?";
}

struct MonteCarloResult {
  int runs = 0, ok = 0, degraded = 0, lost = 0, rejected = 0, false_accepts = 0;
  double worst_ok_d2 = 0.0, worst_ok_error_mm = 0.0;
};

MonteCarloResult RunMonteCarlo(Fault fault, int runs, std::uint64_t base_seed) {
  MonteCarloResult r;
  const auto map = CellJunctions();
  for (int run = 0; run < runs; ++run) {
    const std::uint64_t seed = DeriveSeed(base_seed, run);
    Rng rng(seed);
    FaultOptions fo;
    fo.seed = seed;
    switch (fault) {
      case Fault::kStuckPan:
        fo.stuck_joint = kPan;
        fo.stuck_after_moves = 8;  // a few junctions into the fix
        break;
      case Fault::kShortSilent:
        fo.short_joint = kTilt;
        fo.short_probability = 0.5;
        break;
      case Fault::kShortTimeout:
        fo.short_joint = kTilt;
        fo.short_probability = 0.2;
        fo.short_reports_timeout = true;
        break;
      case Fault::kDrops:
        fo.drop_probability = 0.1;
        break;
      case Fault::kKnock:
        fo.knock_after_grabs = 12;  // in the middle of the fix
        break;
      default:
        break;
    }
    Rig rig(seed, fo);
    // The robot near the middle of the cell, heading anywhere; the head 0.5 m above it.
    const Pose3 world_T_robot =
        PoseFromXyzRpy(Vec3(Uniform(rng, -0.3, 0.3), Uniform(rng, -0.4, 0.4), 0.0),
                       Vec3(DegToRad(Uniform(rng, -3, 3)), DegToRad(Uniform(rng, -3, 3)),
                            DegToRad(Uniform(rng, -180, 180))));
    rig.truth.robot_T_head = PoseFromXyzRpy(Vec3(0, 0, 0.5), Vec3::Zero());
    std::set<int> occluded, mis;
    if (fault == Fault::kOccluded) occluded = {0, 5, 10, 15, 20, 25, 30, 35};
    if (fault == Fault::kMisDetected) mis = {1, 6, 11, 16, 21, 26, 31, 36};
    auto measurer = std::make_shared<FaultyVergingMeasurer>(
        rig, world_T_robot * rig.truth.robot_T_head, occluded, mis, DeriveSeed(seed, 3));
    localization::Localizer localizer(map, measurer, rig.truth, rig.head.spec());
    // A guess 0.1 m and 3 deg off.
    const Pose3 guess =
        world_T_robot * PoseFromXyzRpy(Vec3(0.07, -0.05, 0.03), Vec3(0.01, -0.02, 0.05));
    const localization::LocalizationSummary s = localizer.Localize(guess);
    ++r.runs;
    switch (s.status) {
      case localization::LocalizationStatus::kOk:
        ++r.ok;
        break;
      case localization::LocalizationStatus::kDegraded:
        ++r.degraded;
        break;
      case localization::LocalizationStatus::kLost:
        ++r.lost;
        break;
      case localization::LocalizationStatus::kRejected:
        ++r.rejected;
        break;
    }
    if (s.status == localization::LocalizationStatus::kOk) {
      const Vec6 e = localization::TangentBetween(world_T_robot, s.world_T_robot);
      const double d2 = e.dot(s.covariance.ldlt().solve(e));
      r.worst_ok_d2 = std::max(r.worst_ok_d2, d2);
      r.worst_ok_error_mm = std::max(r.worst_ok_error_mm, e.head<3>().norm() * 1e3);
      if (d2 > kChi2_6dof_3sigma) ++r.false_accepts;
    }
  }
  return r;
}

class LocalizerUnderFaults : public ::testing::TestWithParam<Fault> {};

// Over 20 seeded fixes per fault, no fix is OK with a pose outside 3 sigma of its own
// covariance (6-DOF chi-square at 0.9973). Flagged fixes (DEGRADED, LOST, REJECTED) are
// fine: that is the point.
TEST_P(LocalizerUnderFaults, NoFalseAccepts) {
  const std::uint64_t seed = verge::test::TestSeed(900 + static_cast<int>(GetParam()));
  SCOPED_TRACE(verge::test::SeedTrace(seed));
  const MonteCarloResult r = RunMonteCarlo(GetParam(), 20, seed);
  ::testing::Test::RecordProperty("fault", FaultName(GetParam()));
  std::printf(
      "[ faults ] %-34s runs %d  OK %d  DEGRADED %d  LOST %d  REJECTED %d  "
      "false accepts %d  worst OK: d2 %.2f, %.2f mm\n",
      FaultName(GetParam()), r.runs, r.ok, r.degraded, r.lost, r.rejected, r.false_accepts,
      r.worst_ok_d2, r.worst_ok_error_mm);
  EXPECT_EQ(r.false_accepts, 0);
  if (GetParam() == Fault::kNone) {
    // Without faults the localiser must work: nearly every fix OK.
    EXPECT_GE(r.ok, 18);
  }
}

INSTANTIATE_TEST_SUITE_P(Faults, LocalizerUnderFaults,
                         ::testing::Values(Fault::kNone, Fault::kStuckPan, Fault::kShortSilent,
                                           Fault::kShortTimeout, Fault::kDrops, Fault::kOccluded,
                                           Fault::kMisDetected, Fault::kKnock),
                         [](const ::testing::TestParamInfo<Fault>& param_info) {
                           std::string n = FaultName(param_info.param);
                           std::string out;
                           for (char c : n)
                             out += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
                           return out;
                         });

}  // namespace
}  // namespace verge::measurement
