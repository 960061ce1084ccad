// JunctionMeasurers that drive a real or simulated head through measurement::HeadDriver:
//  * VergingMeasurer: the paper's closed loop (measurement/verging.hpp) with the CAD
//    junction tracker on the images (measurement/cad_detector.hpp);
//  * PhotogrammetryMeasurer: the baseline of the paper's section IV: cameras held parallel
//    (vergence at its calibrated zero), the head pointed at the junction, one stereo pair,
//    the same junction tracker, bearings for the same solver.
// The head may be simulated or real: nothing here knows which. The junction detector is the
// CAD junction tracker unless a JunctionDetectorSource supplies another one.
// Thread safety: one measurer drives one head from one thread at a time.
#pragma once

#include <memory>
#include <string>

#include "verge/cad/model.hpp"
#include "verge/localization/localizer.hpp"
#include "verge/localization/measurer.hpp"
#include "verge/measurement/head_driver.hpp"
#include "verge/measurement/junction_tracker.hpp"
#include "verge/measurement/verging.hpp"

namespace verge::localization {

struct HeadMeasurerOptions {
  measurement::VergeOptions verge;              // loop options (verging only)
  measurement::JunctionTrackerOptions tracker;  // junction tracker
  cad::ViewOptions view;                        // CAD predictions per view
  double centring_sigma_px = 0.1;  // detector accuracy used in the covariance (1 sigma)
  // JunctionMeasurer::miss_probability. The CAD junction tracker on rendered images of the
  // mockup missed 5 of 16, 6 of 16 and 7 of 18 junctions predicted visible from fixes
  // within a millimetre of the truth (docs/localization.md); 0.4 leaves room.
  double miss_probability = 0.4;
  // JunctionMeasurer::spurious_probability: on the rendered mockup, 1 of 14 pooled
  // measurements from a 0.3 m / 10 deg guess lay farther than the coarse tolerance from
  // every junction under a fix 0.5 mm from the truth, 0 of 46 from a 6 cm guess.
  double spurious_probability = 0.05;
  void Validate() const;
};

// Where a head measurer's junction detectors come from, for a detector other than the CAD
// junction tracker: another tracker, a fiducial detector, or a synthetic detector that
// projects a simulation's truth (verge::evaluation's synthetic engine). The measurer asks
// for one detector per Measure call, from its own thread, and runs it on the head's frames.
// A supplied detector gets no search window: it decides itself where it looks.
class JunctionDetectorSource {
 public:
  virtual ~JunctionDetectorSource() = default;
  // A detector of junction `junction_id` (CAD position p_in_world, world frame, metres) for
  // a head believed to be at world_T_head_estimate. Never null.
  virtual std::unique_ptr<measurement::JunctionDetector> MakeDetector(
      int junction_id, const Vec3& p_in_world, const Pose3& world_T_head_estimate) = 0;
  // A detector for a look (JunctionMeasurer::Look) at junction `junction_id`, or null when
  // this source's detectors cannot tell a glance from a measurement (the default): the
  // measurer then does not look, and every look is kOutOfView.
  virtual std::unique_ptr<measurement::JunctionDetector> MakeLookDetector(
      int junction_id, const Vec3& p_in_world, const Pose3& world_T_head_estimate) {
    (void)junction_id;
    (void)p_in_world;
    (void)world_T_head_estimate;
    return nullptr;
  }
};

// What both head measurers share: the model, the head, the believed calibration, the options
// and where detectors come from. The head must outlive the measurer. `believed`: the head
// calibration the software uses (nominal or calibrated). `detectors`: null for the CAD
// junction tracker (measurement::CadJunctionDetector with options.tracker and options.view).
class HeadMeasurer : public JunctionMeasurer {
 public:
  ~HeadMeasurer() override;
  // The three-argument Measure is the four-argument one with the tracker's own window.
  JunctionMeasurement Measure(int junction_id, const Vec3& p_in_world,
                              const Pose3& world_T_head_estimate) override;
  using JunctionMeasurer::Measure;
  double miss_probability() const override { return options_.miss_probability; }
  double spurious_probability() const override { return options_.spurious_probability; }
  measurement::JointVector CurrentEncoders() const override;
  // The junction tracker (or the source's look detector) on the last frame of the last
  // Measure, or on a frame grabbed for it; the window is the one Measure would search
  // (search_half_size_px widening the tracker's), and it must lie inside both images.
  JunctionLook Look(int junction_id, const Vec3& p_in_world, const Pose3& world_T_head_estimate,
                    double search_half_size_px) override;

 protected:
  // Throws verge::Error naming `what` on a null model or invalid options.
  HeadMeasurer(const char* what, std::shared_ptr<const cad::Model> model,
               measurement::HeadDriver& head, measurement::HeadCalibration believed,
               HeadMeasurerOptions options, std::shared_ptr<JunctionDetectorSource> detectors);
  // The detector of one Measure call: the source's, or the CAD junction tracker with its
  // window widened to search_half_size_px (never narrowed).
  std::unique_ptr<measurement::JunctionDetector> MakeDetector(int junction_id,
                                                              const Vec3& p_in_world,
                                                              const Pose3& world_T_head_estimate,
                                                              double search_half_size_px) const;

  // The head as the measurers drive it: every call goes to the head given, and the last
  // stereo frame grabbed since Forget() is kept for Look.
  class FrameKeeper;
  measurement::HeadDriver& head();
  // Starts a Measure: the frame kept from before is no longer the view (the robot may move
  // between two Measure calls).
  void Forget();
  std::shared_ptr<const cad::Model> model_;
  measurement::HeadDriver& head_;
  measurement::HeadCalibration believed_;
  HeadMeasurerOptions options_;
  std::shared_ptr<JunctionDetectorSource> detectors_;  // null: the CAD junction tracker

 private:
  std::unique_ptr<FrameKeeper> keeper_;
};

class VergingMeasurer : public HeadMeasurer {
 public:
  VergingMeasurer(std::shared_ptr<const cad::Model> model, measurement::HeadDriver& head,
                  measurement::HeadCalibration believed, HeadMeasurerOptions options = {},
                  std::shared_ptr<JunctionDetectorSource> detectors = nullptr);
  Method method() const override { return Method::kVerging; }
  using HeadMeasurer::Measure;
  // A window wider than the tracker's (options.tracker.window_half_size_px) widens it;
  // narrower ones leave it (the coarse stage asks for wide windows, the fine stage's are
  // at most the tracker's).
  JunctionMeasurement Measure(int junction_id, const Vec3& p_in_world,
                              const Pose3& world_T_head_estimate,
                              double search_half_size_px) override;
  // The loop summary of the last Measure (for reports).
  const measurement::VergeSummary& last_summary() const { return last_; }

 private:
  measurement::VergeSummary last_;
};

class PhotogrammetryMeasurer : public HeadMeasurer {
 public:
  // `believed`: calibrated intrinsics (e.g. from cv::calibrateCamera) and head geometry.
  PhotogrammetryMeasurer(std::shared_ptr<const cad::Model> model, measurement::HeadDriver& head,
                         measurement::HeadCalibration believed, HeadMeasurerOptions options = {},
                         std::shared_ptr<JunctionDetectorSource> detectors = nullptr);
  Method method() const override { return Method::kPhotogrammetry; }
  using HeadMeasurer::Measure;
  // Widens the tracker's window as VergingMeasurer does.
  JunctionMeasurement Measure(int junction_id, const Vec3& p_in_world,
                              const Pose3& world_T_head_estimate,
                              double search_half_size_px) override;

 private:
  // Shots between two vergence moves share the vergence joints' true angles inside their
  // counts (BearingObservation::vergence_group); a move starts a new group.
  int vergence_group_ = 0;
};

// One call from a CAD model and a head to a localiser: a ModelJunctionMap of the model, a
// VergingMeasurer (Method::kVerging) or PhotogrammetryMeasurer (Method::kPhotogrammetry) on
// `head` with the CAD junction tracker, and a Localizer with head.spec(). The head must
// outlive the localiser. Throws verge::Error on a null model or invalid options.
std::unique_ptr<Localizer> MakeLocalizer(std::shared_ptr<const cad::Model> model,
                                         measurement::HeadDriver& head,
                                         const measurement::HeadCalibration& calibration,
                                         LocalizerOptions options = {},
                                         Method method = Method::kVerging,
                                         HeadMeasurerOptions measurer_options = {});

}  // namespace verge::localization
