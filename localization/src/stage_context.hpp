// What every stage of the localiser reads (internal): the junction map, the measurer, the
// head as the software believes it is and the options, with the few computations the
// stages share (the 3-sigma search window of a candidate, the head-frame point of a
// measurement, the innovation gate). The stages are, in the order Localizer::Localize runs
// them: the fine stage (fine_stage.hpp), the coarse stage (coarse_stage.hpp), the fine
// stage from each coarse hypothesis with active probing (disambiguation.hpp), and the
// verdict (verdict.hpp). Prediction and selection of candidates is selection.hpp.
#pragma once

#include <chrono>
#include <map>
#include <memory>
#include <set>
#include <vector>

#include "verge/localization/localizer.hpp"

namespace verge::localization::internal {

using Clock = std::chrono::steady_clock;
inline double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

// P(X >= k) for X ~ Binomial(n, q): the chance of at least k misses in n searches at the
// miss rate q.
double BinomialTailAtLeast(int k, int n, double q);

// Squared Mahalanobis distance of a whitened residual r with whitened Jacobian H under
// pose covariance P: r^T (I + A A^T + s H P H^T)^-1 r, with s = +1 for an innovation (the
// measurement is not yet in P) and s = -1 for a residual of a measurement inside P; A is
// the residual's whitened sensitivity to the calibration error (CalibrationSensitivity,
// 0 columns when the calibration is taken as exact).
double Mahalanobis2(const Eigen::VectorXd& r, const Eigen::Matrix<double, Eigen::Dynamic, 6>& H,
                    const Mat6& P, double sign, const Eigen::MatrixXd& A);

// The report of measurement m of candidate c by `stage`, its outcome the MeasureStatus.
JunctionReport ReportOf(const Candidate& c, const JunctionMeasurement& m, JunctionStage stage);

// The pose measurement of a successful JunctionMeasurement of candidate c.
PoseMeasurement ToPoseMeasurement(const Candidate& c, const JunctionMeasurement& m);

// A measurement of some junction (which one is not trusted): the raw observation and the
// point it triangulates to in the head frame (metres).
struct PooledObservation {
  PoseMeasurement measurement;
  Vec3 p_in_head = Vec3::Zero();
  std::vector<MeasuredLine> lines;  // JunctionMeasurement::lines
  double line_sigma_rad = 0.0;
};

// What the fine stages saw of each junction (LocalizerOptions::miss_prior_visits): visits
// and misses, both fractional once aged.
class MissHistory {
 public:
  void Record(int junction_id, bool missed);
  // Keeps `keep` of every count (a new fix: what was seen from elsewhere counts less).
  void Age(double keep);
  // The chance that junction_id is missed: the Beta posterior mean with prior mean q and
  // prior weight n0 visits.
  double MissProbability(int junction_id, double q, double n0) const;

 private:
  struct Counts {
    double visits = 0.0;
    double misses = 0.0;
  };
  std::map<int, Counts> counts_;
};

struct LocalizerContext {
  std::shared_ptr<const JunctionMap> map;
  std::shared_ptr<JunctionMeasurer> measurer;
  measurement::HeadCalibration calibration;
  measurement::HeadSpec spec;
  LocalizerOptions options;
  // The calibration the measurer reads its pixels through (the one given); `calibration`
  // departs from it once refined along a walk (LocalizerOptions::refine_calibration).
  measurement::HeadCalibration measured_with{};
  bool refined = false;
  // Learned along the localiser's life by the fine stages (they take the context as const,
  // what they learn is theirs to write).
  mutable MissHistory misses;

  // The pose measurement of a successful JunctionMeasurement of candidate c, with the
  // model-error terms of its junction (LocalizerOptions::model_tolerance).
  PoseMeasurement ToPose(const Candidate& c, const JunctionMeasurement& m) const;
  // A measurement as this localiser's calibration reads it (its bearing's pixels read
  // again through the refined intrinsics once the calibration was refined).
  JunctionMeasurement Read(JunctionMeasurement m) const;
  // The motion bound (s) of visiting candidate c from where the head is now
  // (JunctionReport::motion_bound_s): HeadSpec::MotionTime to the predicted fixation plus
  // one frame.
  double MotionBound(const Candidate& c) const;
  // 3-sigma radius (px) of the predicted pixel of candidate c under pose covariance P.
  double PredictedRadiusPx(const Candidate& c, const Pose3& world_T_robot, const Mat6& P) const;
  // The search window half size (px) asked of the measurer for candidate c: the 3-sigma
  // radius clamped to LocalizerOptions::search_window.
  double SearchHalfSizePx(const Candidate& c, const Pose3& world_T_robot, const Mat6& P) const;
  // The head-frame point a measurement sees (pose independent); false when it cannot be
  // triangulated. p_in_head_start: where the junction was predicted.
  bool HeadPoint(const JunctionMeasurement& m, const Vec3& p_in_head_start, Vec3* p_in_head) const;
  // The coarse stage's view of a pooled observation: its point and lines in the robot frame.
  CoarsePoint PointOf(const PooledObservation& ob) const;
  // Whether some CAD junction explains observation `ob` under world_T_robot with tangent
  // covariance P: the squared Mahalanobis distance of its innovation (measurement plus
  // pose uncertainty) within the gate for the measurement's dimension, and with
  // CoarseOptions::check_lines its lines along the junction's branches (LinesAgree, at the
  // rotation sigma P allows).
  bool Explained(const PooledObservation& ob, const Pose3& world_T_robot, const Mat6& P) const;
  // The coarse inlier tolerance (m) at a range (m): base + per_m2 * range^2.
  double InlierTolerance(double range_m) const {
    return options.coarse.inlier_base_m + options.coarse.inlier_per_m2 * range_m * range_m;
  }
};

}  // namespace verge::localization::internal
