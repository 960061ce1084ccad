// Junction selection from a pose guess: which junctions the head can verge on
// from here, which of them add most to the pose, and in what order to visit them.
// Thread safety: free functions without shared state.
#pragma once

#include <set>
#include <vector>

#include "verge/localization/junction_map.hpp"
#include "verge/measurement/head_driver.hpp"
#include "verge/measurement/kinematics.hpp"

namespace verge::localization {

struct SelectionOptions {
  double min_distance_m = 0.7;  // head to junction
  double max_distance_m = 4.0;
  // The fixation's encoders must stay this far inside the joint range.
  double joint_margin_rad = 0.035;  // 2 deg
  // Detectable: at least two branches whose images (in each camera, at the fixation)
  // differ in direction by at least this much, so that two lines cross at the junction.
  double min_branch_angle_rad = 0.35;  // 20 deg
  // ... and each of the two at least this long in the image inside the tracker's window of
  // half size window_half_size_px (a shorter piece, such as the thickness of a plate seen
  // from metres away, is too short for the Hough transform to find).
  double min_branch_px = 20.0;
  int window_half_size_px = 48;
  // Centring noise assumed for the predicted information (pixels, and the focal length in
  // pixels is taken from the calibration).
  double centring_sigma_px = 0.1;
  // Distinct: no other junction the head can see within this many pixels (at the predicted
  // distance, in 3D), so that the tracker cannot confuse it with a neighbour (the twin
  // corner of a thin plate's other face, when it is in view). 0 = off.
  double min_isolation_px = 12.0;
  bool check_visibility = true;
  void Validate() const;  // throws verge::Error naming the field
};

// A junction the head could verge on from the predicted pose.
struct Candidate {
  int junction_id = -1;
  Vec3 p_in_world = Vec3::Zero();
  Vec3 p_in_head = Vec3::Zero();                                         // predicted
  measurement::JointVector encoders = measurement::JointVector::Zero();  // predicted fixation
  double distance_m = 0.0;
  // Information this fixation adds to world_T_robot (tangent order of pose_solver.hpp):
  // H^T R^-1 H for the predicted 4x4 covariance R and the residual Jacobian H.
  Mat6 information = Mat6::Zero();
};

// Every junction of `map` that passes the tests above from world_T_robot, except those in
// `exclude`. Deterministic (junction order).
std::vector<Candidate> PredictCandidates(const JunctionMap& map,
                                         const measurement::HeadCalibration& calibration,
                                         const measurement::HeadSpec& spec,
                                         const Pose3& world_T_robot,
                                         const SelectionOptions& options,
                                         const std::set<int>& exclude = {});

// Greedy D-optimal choice: repeatedly adds the candidate that most increases
// log det(prior_information + sum of chosen informations). Returns up to `count` indices
// into `candidates`, in the order chosen. prior_information may be singular.
std::vector<int> SelectDOptimal(const std::vector<Candidate>& candidates,
                                const Mat6& prior_information, int count);

// Greedy choice by information per second of head time: from start_encoders, repeatedly
// visits the candidate with the largest gain of log det(prior_information + sum of chosen
// informations) per second of its visit, the motion time from where the head is then (the
// last chosen candidate's fixation) plus seconds_per_visit (frames, settling; > 0). Returns
// up to `count` indices into `candidates` in visiting order. prior_information may be
// singular.
std::vector<int> SelectPerSecond(const std::vector<Candidate>& candidates,
                                 const Mat6& prior_information, int count,
                                 const measurement::JointVector& start_encoders,
                                 const measurement::HeadSpec& spec, double seconds_per_visit);

// Visiting order of `chosen` (indices into candidates) that keeps head travel short: nearest
// neighbour in motion time from `start_encoders`, then 2-opt. Returns the same indices.
std::vector<int> OrderVisits(const std::vector<Candidate>& candidates, std::vector<int> chosen,
                             const measurement::JointVector& start_encoders,
                             const measurement::HeadSpec& spec);

// Total motion time of visiting `order` from `start_encoders` (seconds).
double TourTime(const std::vector<Candidate>& candidates, const std::vector<int>& order,
                const measurement::JointVector& start_encoders, const measurement::HeadSpec& spec);

}  // namespace verge::localization
