// Fault injection for reliability tests (docs/reliability.md): decorators that make
// any HeadDriver or JunctionDetector misbehave the way real hardware and vision do, with
// every random choice seeded, so that a test can check that each fault gives a clear
// status upstream and never a silently wrong measurement.
//
//  * FaultyHead wraps a HeadDriver&:
//      - stuck encoder: from a chosen move on, one joint keeps reporting the reading it had
//        (the motor still moves: the encoder lies);
//      - motor that stops short: one joint covers only a fraction of each commanded move;
//        either silently (MoveTo says kOk, the encoder tells the truth) or with kTimeout
//        (what a servo with a following-error check reports);
//      - dropped frames: Grab returns kNoFrame, or kOk with an empty image, with a
//        probability;
//      - a camera knocked in the middle of a walk: after a number of grabs the decorator
//        switches to a second driver (e.g. a SimulatedHead whose true mounting is off by
//        2 deg), first moving it to the same encoder readings;
//      - image faults painted into grabbed frames at the pixels where a world point
//        projects (the caller supplies the projection from ground truth): a grey blob over
//        a junction (an occluder not in the CAD model) or the neighbourhood of the junction
//        copied to an offset (a mis-detected, displaced junction).
//  * FaultyDetector wraps a JunctionDetector&: misses (found = false) or detections moved
//    by a fixed pixel offset, for isolating the loop from the tracker.
//  * MakeOccluderPlate: render-only geometry (a square plate between a viewpoint and a
//    point) to append to the simulated head's mesh but not to the CAD model.
// Frames and units: HeadDriver's (encoder radians), pixels as in camera.hpp, world = CAD.
// Thread safety: like the drivers they wrap, one thread at a time.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <vector>

#include "verge/cad/mesh.hpp"
#include "verge/common/geometry.hpp"
#include "verge/common/random.hpp"
#include "verge/measurement/head_driver.hpp"
#include "verge/measurement/verging.hpp"

namespace verge::simulation {

// Pixel (distorted, as grabbed) where a world point appears in one camera of the head at its
// current position, or nullopt when it is not in view. Tests build it from the simulated
// head's ground truth (SimulatedHead::WorldTCamera and the true intrinsics).
using WorldProjector =
    std::function<std::optional<Vec2>(measurement::Side side, const Vec3& p_in_world)>;

struct ImageFault {
  enum class Kind {
    kBlob,      // a uniform grey disc of radius_px centred on the point (an occluder)
    kDisplace,  // the disc of radius_px around the point copied onto the point + offset
  } kind = Kind::kBlob;
  Vec3 p_in_world = Vec3::Zero();
  // kDisplace: the copy lands where p_in_world + offset_in_world projects, so that both
  // cameras see one consistent (wrong) 3D junction.
  Vec3 offset_in_world = Vec3::Zero();
  double radius_px = 12.0;
  int grey = 128;  // kBlob
};

struct FaultOptions {
  std::uint64_t seed = 1;
  // Stuck encoder: joint stuck_joint (0..3, -1 none) reports, from the stuck_after_moves-th
  // MoveTo on (0 = from the start), the reading it had then.
  int stuck_joint = -1;
  int stuck_after_moves = 0;
  // Stop short: joint short_joint (-1 none) ends each move at short_fraction of the way from
  // where it was, with probability short_probability per move; kTimeout when
  // short_reports_timeout, otherwise kOk.
  int short_joint = -1;
  double short_fraction = 0.5;
  double short_probability = 1.0;
  bool short_reports_timeout = false;
  // Dropped frames, per Grab: kNoFrame (drop_as_empty_image = false) or kOk with the left
  // image empty.
  double drop_probability = 0.0;
  bool drop_as_empty_image = false;
  // Knock: after knock_after_grabs grabs (-1 never), forward to the second driver.
  int knock_after_grabs = -1;
  // Image faults (need a projector).
  std::vector<ImageFault> image_faults;
  // Throws verge::Error naming the option.
  void Validate() const;
};

// What the decorator did, for tests and reports.
struct FaultCounters {
  int moves = 0;
  int moves_cut_short = 0;
  int grabs = 0;
  int frames_dropped = 0;
  int frames_painted = 0;  // frames where at least one image fault was drawn
  bool knocked = false;
};

class FaultyHead : public measurement::HeadDriver {
 public:
  // `head` (and `knocked`, when given) must outlive this object. `projector` is needed
  // only for image faults.
  FaultyHead(measurement::HeadDriver& head, FaultOptions options,
             measurement::HeadDriver* knocked = nullptr, WorldProjector projector = nullptr);

  const measurement::HeadSpec& spec() const override { return active().spec(); }
  measurement::HeadStatus MoveTo(const measurement::JointVector& target) override;
  measurement::JointVector ReadEncoders() const override;
  measurement::HeadStatus Grab(measurement::StereoFrame* frame) override;
  measurement::HeadStatus SeekHardStop(int joint, int direction, double* encoder_at_stop) override;
  double HeadTime() const override;

  const FaultCounters& counters() const { return counters_; }
  bool knocked() const { return counters_.knocked; }
  // The driver currently forwarded to (the knocked one after the knock).
  measurement::HeadDriver& active() const { return counters_.knocked ? *knocked_ : head_; }

 private:
  measurement::JointVector Report(measurement::JointVector encoders) const;
  void Knock();
  void Paint(measurement::StereoFrame* frame);

  measurement::HeadDriver& head_;
  measurement::HeadDriver* knocked_;
  WorldProjector projector_;
  FaultOptions options_;
  Rng rng_;
  FaultCounters counters_;
  std::optional<double> stuck_value_;
  double time_before_knock_ = 0.0;  // head time of head_ at the knock
  double knocked_time_at_switch_ = 0.0;
};

// Misses or displaces detections of a wrapped detector.
struct DetectorFaultOptions {
  std::uint64_t seed = 1;
  double miss_probability = 0.0;        // found = false with this probability
  Vec2 offset_left_px = Vec2::Zero();   // added to every left detection
  Vec2 offset_right_px = Vec2::Zero();  // added to every right detection
  void Validate() const;
};

class FaultyDetector : public measurement::JunctionDetector {
 public:
  FaultyDetector(measurement::JunctionDetector& detector, DetectorFaultOptions options);
  measurement::PixelDetection Detect(const measurement::StereoFrame& frame, measurement::Side side,
                                     const Vec2& predicted_pixel,
                                     const measurement::JointVector& q_true) override;
  int misses() const { return misses_; }

 private:
  measurement::JunctionDetector& detector_;
  DetectorFaultOptions options_;
  Rng rng_;
  int misses_ = 0;
};

// A square plate of side size_m (two triangles, both sides visible to the renderer),
// centred on the segment from viewpoint_in_world to p_in_world at `fraction` of the way
// (0 = at the viewpoint, 1 = at the point) and perpendicular to it: it hides the point from
// the viewpoint. Append it to the simulated head's mesh, not to the CAD model.
cad::TriangleMesh MakeOccluderPlate(const Vec3& viewpoint_in_world, const Vec3& p_in_world,
                                    double fraction, double size_m);

}  // namespace verge::simulation
