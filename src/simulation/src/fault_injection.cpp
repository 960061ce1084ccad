#include "verge/simulation/fault_injection.hpp"

#include <algorithm>
#include <cmath>

#include "verge/common/error.hpp"

namespace verge::simulation {

using measurement::HeadDriver;
using measurement::HeadSpec;
using measurement::HeadStatus;
using measurement::JointVector;
using measurement::JunctionDetector;
using measurement::PixelDetection;
using measurement::Side;
using measurement::StereoFrame;

namespace {

bool InUnit(double p) { return p >= 0.0 && p <= 1.0; }

// Draws the disc of `radius` around `c` in uniform grey.
void PaintBlob(Image* image, const Vec2& c, double radius, int grey) {
  const int x0 = std::max(0, static_cast<int>(std::floor(c.x() - radius)));
  const int x1 = std::min(image->width - 1, static_cast<int>(std::ceil(c.x() + radius)));
  const int y0 = std::max(0, static_cast<int>(std::floor(c.y() - radius)));
  const int y1 = std::min(image->height - 1, static_cast<int>(std::ceil(c.y() + radius)));
  const auto value = static_cast<std::uint8_t>(std::clamp(grey, 0, 255));
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      if ((Vec2(x, y) - c).squaredNorm() <= radius * radius) {
        for (int ch = 0; ch < image->channels; ++ch) image->at(x, y, ch) = value;
      }
    }
  }
}

// Copies the disc of `radius` around `from` onto the disc around `to` (whole-pixel shift,
// nearest pixel): the junction's appearance moves to `to`.
void PaintDisplaced(Image* image, const Vec2& from, const Vec2& to, double radius) {
  const Image source = *image;
  const int dx = static_cast<int>(std::lround(to.x() - from.x()));
  const int dy = static_cast<int>(std::lround(to.y() - from.y()));
  const int r = static_cast<int>(std::ceil(radius));
  const int cx = static_cast<int>(std::lround(from.x()));
  const int cy = static_cast<int>(std::lround(from.y()));
  for (int y = cy - r; y <= cy + r; ++y) {
    for (int x = cx - r; x <= cx + r; ++x) {
      if ((x - cx) * (x - cx) + (y - cy) * (y - cy) > r * r) continue;
      const int tx = x + dx, ty = y + dy;
      if (x < 0 || y < 0 || x >= source.width || y >= source.height) continue;
      if (tx < 0 || ty < 0 || tx >= image->width || ty >= image->height) continue;
      for (int ch = 0; ch < image->channels; ++ch) image->at(tx, ty, ch) = source.at(x, y, ch);
    }
  }
}

}  // namespace

void FaultOptions::Validate() const {
  VERGE_THROW_IF(stuck_joint < -1 || stuck_joint > 3,
                 "FaultOptions.stuck_joint must be -1 or a joint index 0..3, got " << stuck_joint);
  VERGE_THROW_IF(stuck_after_moves < 0, "FaultOptions.stuck_after_moves must be >= 0");
  VERGE_THROW_IF(short_joint < -1 || short_joint > 3,
                 "FaultOptions.short_joint must be -1 or a joint index 0..3, got " << short_joint);
  VERGE_THROW_IF(!(short_fraction >= 0.0 && short_fraction < 1.0),
                 "FaultOptions.short_fraction must be in [0, 1), got " << short_fraction);
  VERGE_THROW_IF(!InUnit(short_probability), "FaultOptions.short_probability must be in [0, 1]");
  VERGE_THROW_IF(!InUnit(drop_probability), "FaultOptions.drop_probability must be in [0, 1]");
  VERGE_THROW_IF(knock_after_grabs < -1, "FaultOptions.knock_after_grabs must be >= -1");
  for (const ImageFault& f : image_faults) {
    VERGE_THROW_IF(!(f.radius_px > 0.0 && f.radius_px < 1000.0),
                   "FaultOptions.image_faults: radius_px must be in (0, 1000)");
    VERGE_THROW_IF(!f.p_in_world.allFinite() || !f.offset_in_world.allFinite(),
                   "FaultOptions.image_faults: points must be finite");
  }
}

FaultyHead::FaultyHead(HeadDriver& head, FaultOptions options, HeadDriver* knocked,
                       WorldProjector projector)
    : head_(head),
      knocked_(knocked),
      projector_(std::move(projector)),
      options_(std::move(options)),
      rng_(DeriveSeed(options_.seed, 0xFA17)) {
  options_.Validate();
  VERGE_THROW_IF(options_.knock_after_grabs >= 0 && knocked_ == nullptr,
                 "FaultyHead: knock_after_grabs is set but no knocked head was given");
  VERGE_THROW_IF(!options_.image_faults.empty() && !projector_,
                 "FaultyHead: image faults need a projector");
  if (options_.stuck_joint >= 0 && options_.stuck_after_moves == 0) {
    stuck_value_ = head_.ReadEncoders()[options_.stuck_joint];
  }
}

JointVector FaultyHead::Report(JointVector encoders) const {
  if (stuck_value_) encoders[options_.stuck_joint] = *stuck_value_;
  return encoders;
}

HeadStatus FaultyHead::MoveTo(const JointVector& target) {
  HeadDriver& h = active();
  if (options_.stuck_joint >= 0 && !stuck_value_ && counters_.moves == options_.stuck_after_moves) {
    stuck_value_ = h.ReadEncoders()[options_.stuck_joint];
  }
  ++counters_.moves;
  // Draw every move so that the random stream does not depend on the targets.
  const double u = Uniform(rng_, 0.0, 1.0);
  if (options_.short_joint >= 0 && u < options_.short_probability) {
    const int j = options_.short_joint;
    // Limits are checked on the commanded target, as the real driver would.
    const HeadSpec& s = h.spec();
    for (int i = 0; i < 4; ++i) {
      if (!std::isfinite(target[i]) || target[i] < s.min_rad[i] || target[i] > s.max_rad[i]) {
        return HeadStatus::kJointLimit;
      }
    }
    const JointVector from = h.ReadEncoders();
    JointVector partial = target;
    partial[j] = from[j] + options_.short_fraction * (target[j] - from[j]);
    const HeadStatus st = h.MoveTo(partial);
    if (st != HeadStatus::kOk) return st;
    if (std::abs(target[j] - from[j]) > 0.5 * s.resolution_rad[j]) ++counters_.moves_cut_short;
    return options_.short_reports_timeout ? HeadStatus::kTimeout : HeadStatus::kOk;
  }
  return h.MoveTo(target);
}

JointVector FaultyHead::ReadEncoders() const { return Report(active().ReadEncoders()); }

void FaultyHead::Knock() {
  const JointVector encoders = head_.ReadEncoders();
  time_before_knock_ = head_.HeadTime();
  // Bring the second head to where the first one is; that move is not head time.
  knocked_->MoveTo(encoders);
  knocked_time_at_switch_ = knocked_->HeadTime();
  counters_.knocked = true;
}

HeadStatus FaultyHead::Grab(StereoFrame* frame) {
  if (!counters_.knocked && options_.knock_after_grabs >= 0 &&
      counters_.grabs >= options_.knock_after_grabs) {
    Knock();
  }
  ++counters_.grabs;
  const double u = Uniform(rng_, 0.0, 1.0);
  const HeadStatus st = active().Grab(frame);
  if (st != HeadStatus::kOk) return st;
  frame->encoders = Report(frame->encoders);
  if (u < options_.drop_probability) {
    ++counters_.frames_dropped;
    if (!options_.drop_as_empty_image) return HeadStatus::kNoFrame;
    frame->left = Image();
    return HeadStatus::kOk;
  }
  Paint(frame);
  return HeadStatus::kOk;
}

void FaultyHead::Paint(StereoFrame* frame) {
  bool painted = false;
  for (const ImageFault& f : options_.image_faults) {
    for (Side side : {Side::kLeft, Side::kRight}) {
      Image* image = side == Side::kLeft ? &frame->left : &frame->right;
      if (image->empty()) continue;
      const std::optional<Vec2> at = projector_(side, f.p_in_world);
      if (!at) continue;
      if (f.kind == ImageFault::Kind::kBlob) {
        PaintBlob(image, *at, f.radius_px, f.grey);
        painted = true;
      } else {
        const std::optional<Vec2> to = projector_(side, f.p_in_world + f.offset_in_world);
        if (!to) continue;
        PaintDisplaced(image, *at, *to, f.radius_px);
        painted = true;
      }
    }
  }
  if (painted) ++counters_.frames_painted;
}

HeadStatus FaultyHead::SeekHardStop(int joint, int direction, double* encoder_at_stop) {
  const HeadStatus st = active().SeekHardStop(joint, direction, encoder_at_stop);
  if (st == HeadStatus::kOk && stuck_value_ && joint == options_.stuck_joint) {
    *encoder_at_stop = *stuck_value_;
  }
  return st;
}

double FaultyHead::HeadTime() const {
  if (!counters_.knocked) return head_.HeadTime();
  return time_before_knock_ + knocked_->HeadTime() - knocked_time_at_switch_;
}

void DetectorFaultOptions::Validate() const {
  VERGE_THROW_IF(!InUnit(miss_probability),
                 "DetectorFaultOptions.miss_probability must be in [0, 1]");
  VERGE_THROW_IF(!offset_left_px.allFinite() || !offset_right_px.allFinite(),
                 "DetectorFaultOptions offsets must be finite");
}

FaultyDetector::FaultyDetector(JunctionDetector& detector, DetectorFaultOptions options)
    : detector_(detector), options_(std::move(options)), rng_(DeriveSeed(options_.seed, 0xDE7)) {
  options_.Validate();
}

PixelDetection FaultyDetector::Detect(const StereoFrame& frame, Side side,
                                      const Vec2& predicted_pixel, const JointVector& q_true) {
  const double u = Uniform(rng_, 0.0, 1.0);
  PixelDetection d = detector_.Detect(frame, side, predicted_pixel, q_true);
  if (!d.found) return d;
  if (u < options_.miss_probability) {
    ++misses_;
    d.found = false;
    d.reason = "fault injection: detection missed";
    return d;
  }
  d.pixel += side == Side::kLeft ? options_.offset_left_px : options_.offset_right_px;
  return d;
}

cad::TriangleMesh MakeOccluderPlate(const Vec3& viewpoint_in_world, const Vec3& p_in_world,
                                    double fraction, double size_m) {
  VERGE_THROW_IF(!(fraction > 0.0 && fraction < 1.0),
                 "MakeOccluderPlate: fraction must be in (0, 1), got " << fraction);
  VERGE_THROW_IF(!(size_m > 0.0), "MakeOccluderPlate: size_m must be positive");
  const Vec3 axis = p_in_world - viewpoint_in_world;
  VERGE_THROW_IF(axis.norm() < 1e-6, "MakeOccluderPlate: the viewpoint is at the point");
  const Vec3 n = axis.normalized();
  const Vec3 helper = std::abs(n.z()) < 0.9 ? Vec3::UnitZ() : Vec3::UnitX();
  const Vec3 u = n.cross(helper).normalized() * (0.5 * size_m);
  const Vec3 v = n.cross(u).normalized() * (0.5 * size_m);
  const Vec3 c = viewpoint_in_world + fraction * axis;
  cad::TriangleMesh plate;
  plate.vertices = {c - u - v, c + u - v, c + u + v, c - u + v};
  plate.triangles = {{0, 1, 2}, {0, 2, 3}};
  return plate;
}

}  // namespace verge::simulation
