// "Measure junction j, given where I think the head is": the one thing the localiser asks of
// the measurement engine. The verging loop (measurement/verging.hpp) and the photogrammetry
// baseline implement it through adapters; GeometricMeasurer (geometric_measurer.hpp) is an
// exact simulation of the noise model for tests and Monte Carlo checks.
// Thread safety: a measurer drives a head and is used by one thread at a time.
#pragma once

#include <string>

#include "verge/common/geometry.hpp"
#include "verge/localization/method.hpp"
#include "verge/localization/pose_solver.hpp"
#include "verge/measurement/kinematics.hpp"
#include "verge/measurement/observation.hpp"

namespace verge::localization {

enum class MeasureStatus {
  kOk = 0,
  kNotFound,      // the junction was not where predicted (nothing detected in the window)
  kJointLimit,    // the fixation is outside the joint range
  kNotConverged,  // the loop did not settle
  kHeadFault,     // the driver reported a fault
};
const char* MeasureStatusName(MeasureStatus status);

struct JunctionMeasurement {
  MeasureStatus status = MeasureStatus::kNotFound;
  std::string message;
  PoseMeasurement::Kind kind = PoseMeasurement::Kind::kBearing;
  measurement::BearingObservation bearing;  // when kind == kBearing and status == kOk
  measurement::PointObservation point;      // when kind == kPoint and status == kOk
  double head_time_s = 0.0;                 // head time this measurement took
  int iterations = 0;                       // loop iterations (verging), 0 otherwise
};

class JunctionMeasurer {
 public:
  virtual ~JunctionMeasurer() = default;
  // How this measurer measures (the name reports print is MethodName(method())).
  virtual Method method() const = 0;
  // Measures the junction `junction_id` whose CAD position is p_in_world, pointing the head
  // from the estimate world_T_head_estimate (the robot pose estimate times robot_T_head).
  virtual JunctionMeasurement Measure(int junction_id, const Vec3& p_in_world,
                                      const Pose3& world_T_head_estimate) = 0;
  // The same with a search window: how far from the predicted pixel the junction may be
  // (the localiser asks for 3 sigma of the prediction under the current pose
  // uncertainty). Measurers with a fixed window ignore it (the default).
  virtual JunctionMeasurement Measure(int junction_id, const Vec3& p_in_world,
                                      const Pose3& world_T_head_estimate,
                                      double search_half_size_px) {
    return Measure(junction_id, p_in_world, world_T_head_estimate);
  }
  // Current encoder readings (rad), where the next move starts.
  virtual measurement::JointVector CurrentEncoders() const = 0;
  // The probability that a junction the CAD predicts visible, searched for from (nearly)
  // the true pose, comes back NOT_FOUND (occlusion or contrast the CAD view does not
  // predict, clutter, the tracker's limits). The localiser weighs a pose hypothesis's
  // misses against it with this rate (localizer.hpp, CoarseOptions::miss_alpha).
  virtual double miss_probability() const { return 0.05; }
  // The probability that a measurement reported OK is of no CAD junction at all (a crossing
  // of lines at different depths, a texture corner): the localiser tolerates that many
  // pooled measurements far from every junction under a fix (CoarseOptions::miss_alpha).
  virtual double spurious_probability() const { return 0.02; }
};

}  // namespace verge::localization
