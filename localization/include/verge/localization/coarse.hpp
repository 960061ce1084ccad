// Coarse stage of the localiser: from a guess too poor for the fine loop (its
// predicted pixels lie beyond the tracker's search window), verge on whatever junction each
// window holds, ignore which junction that was meant to be, and find the pose by
// associating the measured 3D points with the CAD junctions: for triples of measured
// points, every triple of CAD junctions near the guess (the map's junction index) at the
// same mutual distances gives a pose (Eigen::umeyama); the pose that puts most measured
// points on CAD junctions wins, unless a distinct pose does as well (ambiguous). When the
// iteration budget ends that search, one triple of the best pose's inliers is enumerated
// whole, so that the twin of a symmetric structure cannot be cut off by the budget. The best
// distinct poses are returned either way; the localiser runs the fine stage from each and
// tells them apart by the measurements each explains and by probing junctions they place
// differently (localizer.cpp, docs/localization.md). Deterministic: every draw comes from
// CoarseOptions::seed. Thread safety: free functions without shared state.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "verge/common/geometry.hpp"
#include "verge/localization/junction_map.hpp"
#include "verge/measurement/kinematics.hpp"
#include "verge/measurement/observation.hpp"

namespace verge::localization {

struct CoarseOptions {
  // The coarse stage runs when the median 3-sigma predicted pixel radius of the candidates
  // exceeds the fine stage's largest search window
  // (LocalizerOptions::search_window.max_half_size_px).
  bool enabled = true;
  int junctions = 8;  // measured by the coarse stage
  // The coarse stage's search window: LocalizerOptions::search_window.coarse_half_size_px.
  int min_inliers = 4;     // points on a CAD junction for a hypothesis to count
  int iterations = 20000;  // pose hypotheses scored at most
  std::uint64_t seed = 1;
  // When the guess predicts fewer than min_inliers candidate junctions (a guess inside a
  // wall, outside the structure or facing away from it), or its windows held fewer than
  // `junctions` points (a guess far from the robot), the stage looks where the prior says
  // junctions are: the candidates of this many poses drawn from the guess's distribution
  // (the guess first; seeded by `seed`), each pointed at from the pose that predicts it,
  // one per head direction (directions less than a coarse window apart are one), the
  // directions most poses predict first. What the head verges on there is a real junction
  // whichever pose is right.
  int scan_poses = 32;
  // Points a scan measures (it tries twice as many directions): a wide prior holds more
  // ways to place a few points on CAD junctions by chance than a guess's neighbourhood does.
  int scan_junctions = 24;
  // A point is on a junction when within base + per_m2 * range^2 (m): the verging depth
  // sigma grows with the square of the range (docs/method.md).
  double inlier_base_m = 0.02;
  double inlier_per_m2 = 0.004;
  // Line signatures (LinesAgree): a measured point whose lines are known
  // (JunctionMeasurement::lines) is on a CAD junction only when every one of its lines lies,
  // under the pose, in both of its camera planes along one of the junction's branches,
  // within line_sigmas * sqrt(line_sigma^2 + rotation sigma^2). Tested on each triple's pose
  // before it is scored (rotation sigma: the triple's distance tolerance over its shortest
  // side), on the refined hypotheses (sigma_rotation_rad; each is then refitted on the points
  // that pass), and by the localiser's disambiguation (the fix's rotation sigma). A chance
  // alignment of points on CAD junctions rarely also aligns the lines; a periodic copy of
  // the structure does, and stays ambiguous. Points without lines are tested by distance
  // alone. Also sets CoarseHypothesis::covariance from the inliers.
  bool check_lines = false;
  double line_sigmas = 3.0;
  // Uncertainty (1 sigma) handed to the fine stage with the coarse pose.
  double sigma_translation_m = 0.02;
  double sigma_rotation_rad = 0.0087;  // 0.5 deg
  // Distinct hypotheses kept in CoarseResult::hypotheses (best first), for the localiser
  // to tell apart actively when the points alone are ambiguous (localizer.hpp). Two
  // hypotheses are distinct when more than 3 sigma (above) apart in translation or rotation.
  int max_hypotheses = 4;
  // The localiser's disambiguation (localizer.hpp): a fine fix wins only when every
  // distinct consistent fix has at least this many more pieces of evidence against it
  // (pooled measurements no CAD junction explains under it, Mahalanobis-consistently, plus
  // its discriminating predictions not found) AND at least this many pooled measurements
  // are explained by the winner and not by it (positive evidence; otherwise LOST) ...
  int min_explained_margin = 2;
  // ... and at least this fraction of all of them.
  double min_explained_fraction = 0.75;
  // While two distinct fixes remain within the margin, up to probe_rounds rounds in which
  // each such fix verges on up to probes_per_round junctions it predicts where the others
  // put no junction.
  int probe_rounds = 3;
  int probes_per_round = 2;
  // A coarse hypothesis's fix is REJECTED when it missed more junctions in its tight
  // windows than the measurer's miss rate (JunctionMeasurer::miss_probability) explains
  // with this probability (binomial tail); any winner when it leaves more pooled
  // measurements far from every junction than the spurious rate
  // (JunctionMeasurer::spurious_probability) explains with it.
  double miss_alpha = 1e-3;
  void Validate() const;  // throws verge::Error naming the field
};

// One pose hypothesis of the coarse stage.
struct CoarseHypothesis {
  Pose3 world_T_robot = Pose3::Identity();  // refined on its inliers (Umeyama)
  int inliers = 0;                          // measured points on a CAD junction
  double rms_m = 0.0;                       // RMS distance of the inliers to their junctions
  // Tangent covariance the fine stage from this hypothesis starts with: the coarse sigmas
  // (CoarseOptions::sigma_*); with check_lines at least what its inliers allow, the largest
  // inlier tolerance in translation and that over the inliers' RMS spread in rotation (a
  // dense structure lets a hypothesis slide onto neighbouring junctions by that much).
  Mat6 covariance = Mat6::Identity();
};

// A line through a measured junction: the normals (robot frame) of the planes through each
// camera's centre and the image line (MeasuredLine, rotated by robot_T_head).
struct CoarseLine {
  Vec3 normal_in_robot[2] = {Vec3::UnitX(), Vec3::UnitX()};  // left, right camera
};

// A measured junction in the robot frame (which junction it is, is not known).
struct CoarsePoint {
  Vec3 p_in_robot = Vec3::Zero();
  double range_m = 0.0;           // from the head
  std::vector<CoarseLine> lines;  // empty: unknown (CoarseOptions::check_lines)
  double line_sigma_rad = 0.0;    // JunctionMeasurement::line_sigma_rad
};

struct CoarseResult {
  bool ok = false;
  Pose3 world_T_robot = Pose3::Identity();
  Mat6 covariance = Mat6::Identity();
  int points = 0;
  int inliers = 0;
  int runner_up_inliers = 0;  // best hypothesis more than 3 sigma away from the winner
  bool ambiguous = false;     // a distinct hypothesis has as many inliers as the best
  // Up to max_hypotheses distinct hypotheses with at least min_inliers inliers, best first
  // (most inliers, then the most likely under the guess: among periodic copies that put as
  // many points on junctions, those nearest the guess in Mahalanobis distance are kept);
  // filled whether or not `ok` (the first is the result when ok). Empty when no pose puts
  // min_inliers points on junctions.
  std::vector<CoarseHypothesis> hypotheses;
  // The distinct hypotheses beyond max_hypotheses with as many inliers as the best (the
  // other copies of a periodic or symmetric structure that the cap left out), in the same
  // order. Once a fix counts the localiser tries a tie that, on the measurements pooled by
  // then, may explain as much as that fix (localizer.hpp).
  std::vector<CoarseHypothesis> tied;
  std::string message;
};

// Aligns `points` to the junctions of `map` near world_T_robot_guess. Hypotheses outside
// the guess's 99.9 % ellipsoid (guess_covariance, tangent of pose_solver.hpp) are refused.
// Not ok (with a message) when fewer than min_inliers points agree or when two distinct
// hypotheses explain the points equally well (a periodic structure: `ambiguous`, and the
// hypotheses are listed for the localiser to tell apart).
CoarseResult AlignPoints(const JunctionMap& map, const std::vector<CoarsePoint>& points,
                         const Pose3& world_T_robot_guess, const Mat6& guess_covariance,
                         const CoarseOptions& options);

// The line test of CoarseOptions::check_lines: whether every line of `point` lies, under
// world_R_robot, in both of its camera planes along a branch of `junction`, within tol_rad
// (|n . d| <= sin(tol_rad) per plane). True for a point without lines or a junction without
// branch directions (nothing to test).
bool LinesAgree(const MapJunction& junction, const CoarsePoint& point, const Mat3& world_R_robot,
                double tol_rad);
// Its tolerance for a pose whose rotation is good to rotation_sigma_rad:
// line_sigmas * sqrt(point.line_sigma_rad^2 + rotation_sigma_rad^2).
double LineTolerance(const CoarsePoint& point, double rotation_sigma_rad, const CoarseOptions& o);

// The 3D point (head frame) a bearing observation sees: Gauss-Newton on the residual of
// HeadKinematics from p_in_head_start. False when it does not converge.
bool TriangulateBearing(const measurement::HeadCalibration& calibration,
                        const measurement::BearingObservation& observation,
                        const Vec3& p_in_head_start, Vec3* p_in_head);

}  // namespace verge::localization
