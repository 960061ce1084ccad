// GeometricMeasurer: a JunctionMeasurer that simulates the outcome of verging (or of the
// photogrammetry baseline) geometrically, with exactly the noise model that the reported
// covariances claim (noise_model.hpp). It renders nothing; it exists so that the solver's
// covariance can be checked for honesty (NEES over Monte Carlo runs) and so that the
// localiser's logic (selection, gating, statuses) can be tested in isolation.
//
// What it does for Measure(j, world_T_head_estimate):
//  1. points the head where the estimate says junction j is (InverseFixate with the
//     NOMINAL calibration); fails with kJointLimit outside the range;
//  2. at the TRUE head pose, looks for the junction nearest to the image centre of the
//     left camera among those of the map that project inside the search window of both
//     cameras and are visible: kNotFound when there is none; when it is another junction
//     than j, the measurement is a mis-association, as a real tracker would make;
//  3. verging: fixates it with the TRUE kinematics, reads quantised encoders; the true
//     joint angles are the reading minus the true zero plus a uniform error of +-half a
//     count; xn is the true image position at those angles plus Gaussian centring noise.
//     Photogrammetry: keeps the vergence at zero and measures the junction's image
//     coordinates with Gaussian detection noise.
//  4. reports the covariance computed with the NOMINAL kinematics (what the software
//     believes), and head time from the motion profile plus the frames grabbed;
//  5. reports the junction's lines (its CAD branches, antiparallel ones as one line) as
//     each TRUE camera sees them at the true joint angles: the plane through the camera
//     centre and the line, turned about the line of sight by a Gaussian angle of
//     line_angle_sigma_rad (the image line's angle error). Lines seen end-on (within
//     min_line_view_angle_rad of the line of sight in either camera) are left out. These
//     draws come from their own seeded stream, so the rest of the simulation is the same
//     with or without them.
// Thread safety: one thread at a time (it holds the head state and a random generator).
#pragma once

#include <memory>
#include <set>

#include "verge/localization/junction_map.hpp"
#include "verge/localization/measurer.hpp"
#include "verge/localization/method.hpp"
#include "verge/measurement/head_driver.hpp"

namespace verge::simulation {

struct GeometricMeasurerOptions {
  localization::Method method = localization::Method::kVerging;
  double centring_sigma_px = 0.1;   // verging: centring noise per image axis
  double detection_sigma_px = 0.3;  // photogrammetry: detection noise per image axis
  int window_half_size_px = 48;     // default search window around the predicted junction
  // JunctionMeasurer::miss_probability: this simulation misses a visible junction only
  // when its window does not hold it (or clips it at the image border).
  double miss_probability = 0.02;
  // JunctionMeasurer::spurious_probability: every measurement of this simulation is of a
  // real junction (mis_detected ones lie within mis_detection_offset_m of theirs).
  double spurious_probability = 0.0;
  // Step 5: 1-sigma angle error of an image line. A Hough line fitted to the edge pixels
  // across a window of 2w px, each within detection_sigma_px, is good to about
  // sqrt(12) * sigma / (2w): 0.011 rad with the defaults (0.3 px, w = 48).
  double line_angle_sigma_rad = 0.011;
  double min_line_view_angle_rad = 0.17;  // 10 deg
  int frames_per_fixation = 4;            // frames grabbed by the loop (head time)
  double settle_time_s = 0.02;            // after each move
  std::uint64_t seed = 1;
  // Junctions that are mis-detected: their measurement is made on a point offset by
  // mis_detection_offset_m (world frame) from the true junction (for outlier tests).
  std::set<int> mis_detected;
  Vec3 mis_detection_offset_m = Vec3(0.0, 0.0, 0.03);
  void Validate() const;
};

class GeometricMeasurer : public localization::JunctionMeasurer {
 public:
  // `truth`: the head as it really is; `nominal`: as the software believes it is.
  GeometricMeasurer(std::shared_ptr<const localization::JunctionMap> map,
                    measurement::HeadCalibration truth, measurement::HeadCalibration nominal,
                    measurement::HeadSpec spec, GeometricMeasurerOptions options);
  ~GeometricMeasurer() override;

  // Where the robot really is (the simulation's ground truth).
  void SetRobotPose(const Pose3& world_T_robot);
  localization::Method method() const override;
  double miss_probability() const override;
  double spurious_probability() const override;
  // search_half_size_px <= 0: options.window_half_size_px.
  localization::JunctionMeasurement Measure(int junction_id, const Vec3& p_in_world,
                                            const Pose3& world_T_head_estimate,
                                            double search_half_size_px) override;
  localization::JunctionMeasurement Measure(int junction_id, const Vec3& p_in_world,
                                            const Pose3& world_T_head_estimate) override {
    return Measure(junction_id, p_in_world, world_T_head_estimate, 0.0);
  }
  measurement::JointVector CurrentEncoders() const override;
  double HeadTime() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace verge::simulation
