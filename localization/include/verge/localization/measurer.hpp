// "Measure junction j, given where I think the head is": the one thing the localiser asks of
// the measurement engine. The verging loop (measurement/verging.hpp) and the photogrammetry
// baseline implement it through adapters; GeometricMeasurer (geometric_measurer.hpp) is an
// exact simulation of the noise model for tests and Monte Carlo checks.
// Thread safety: a measurer drives a head and is used by one thread at a time.
#pragma once

#include <string>
#include <vector>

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
  // Not visited: looked for first in the view the head already had (JunctionMeasurer::Look)
  // and not seen there. Only the localiser's reports carry it; Measure never returns it.
  kNotSeen,
};
const char* MeasureStatusName(MeasureStatus status);

// A line through a measured junction as the two cameras saw it at the fixation: per camera
// the unit normal (head frame) of the plane through that camera's centre and the image
// line. A 3D line through the junction lies in both planes (n . d = 0 for its direction d).
// The two planes meet at the vergence angle, so intersecting them fixes d poorly along the
// line of sight; the localiser tests a CAD line against each plane instead.
struct MeasuredLine {
  Vec3 normal_in_head[2] = {Vec3::UnitX(), Vec3::UnitX()};  // left, right camera
};

struct JunctionMeasurement {
  MeasureStatus status = MeasureStatus::kNotFound;
  std::string message;
  PoseMeasurement::Kind kind = PoseMeasurement::Kind::kBearing;
  measurement::BearingObservation bearing;  // when kind == kBearing and status == kOk
  measurement::PointObservation point;      // when kind == kPoint and status == kOk
  double head_time_s = 0.0;                 // head time this measurement took
  int iterations = 0;                       // loop iterations (verging), 0 otherwise
  // The lines the measurer found through the junction (status kOk), each in both images;
  // empty when it does not report them. line_sigma_rad: 1 sigma of each plane's angle about
  // the camera's line of sight (the image line's angle error).
  std::vector<MeasuredLine> lines;
  double line_sigma_rad = 0.0;
};

// What the view the head already has shows of a junction (JunctionMeasurer::Look).
enum class LookStatus {
  kOutOfView = 0,  // not predicted in both images with its search window inside them, or
                   // the measurer cannot look (it has no images)
  kSeen,           // detected in both images near its prediction
  kNotSeen,        // predicted inside both images, not detected in at least one of them
};
const char* LookStatusName(LookStatus status);  // "OUT_OF_VIEW", "SEEN", "NOT_SEEN"

struct JunctionLook {
  LookStatus status = LookStatus::kOutOfView;
  std::string message;       // the detector's reason when not seen
  double head_time_s = 0.0;  // head time of the look: a frame when one had to be grabbed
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
  // Looks for junction `junction_id` in the images of where the head points now, without
  // moving it: the last stereo frame of this measurer's last Measure while the encoders
  // read where it was grabbed, else one frame grabbed for the look. The detector is the one
  // Measure would use, with the same search window about the junction's predicted pixels.
  // Precondition: the robot has not moved since that Measure (the localiser looks only
  // between the visits of one fix). The default, a measurer without images: kOutOfView.
  virtual JunctionLook Look(int junction_id, const Vec3& p_in_world,
                            const Pose3& world_T_head_estimate, double search_half_size_px) {
    (void)junction_id;
    (void)p_in_world;
    (void)world_T_head_estimate;
    (void)search_half_size_px;
    return {};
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
