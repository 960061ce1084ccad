// How far the structure may stand from its CAD model: the as-built tolerance of its parts.
// Each CAD part (cad::Model::parts) is taken as displaced rigidly from its design position
// by an unknown shift and small rotation about its centroid, each component Gaussian with
// these standard deviations. The pose solver estimates one such offset per part measured
// and marginalises it (a displaced plate moves all its corners together: its junctions are
// correlated, not independent).
#pragma once

namespace verge::localization {

struct ModelTolerance {
  double part_shift_sigma_m = 0.0;       // 1 sigma per axis of a part's shift, metres
  double part_rotation_sigma_rad = 0.0;  // 1 sigma per axis of its rotation, radians
  // The largest sigmas (beyond them the CAD does not describe the structure).
  static constexpr double kMaxShiftSigmaM = 1.0;
  static constexpr double kMaxRotationSigmaRad = 0.5;
  // A part found beyond its tolerance (the localiser's part test) keeps its offset with a
  // shift prior this many times wider (its rotation prior unchanged, so that the linear
  // model of the rotation stays valid): its junctions then follow the part instead of
  // dragging the pose, and a 10-sigma departure is shrunk towards the design by 1 %.
  static constexpr double kDisplacedShiftScale = 10.0;
  // True when the model is taken as exact (no model-error term).
  bool exact() const { return part_shift_sigma_m == 0.0 && part_rotation_sigma_rad == 0.0; }
  // Throws verge::Error when a sigma is negative, not finite, or absurd (beyond 1 m / 0.5 rad).
  void Validate() const;
};

}  // namespace verge::localization
