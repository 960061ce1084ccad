// Geometric fakes for the verging, calibration and photogrammetry tests: a head that moves
// true joints through the TRUE calibration (encoder quantisation with the shaft anywhere
// inside a count, limits, hard stops, motion time) but grabs no images, and detectors that
// project the truth with Gaussian noise.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>

#include "verge/common/random.hpp"
#include "verge/measurement/calibration.hpp"
#include "verge/measurement/head_driver.hpp"
#include "verge/measurement/kinematics.hpp"
#include "verge/measurement/verging.hpp"
#include "verge/simulation/geometric_head.hpp"

namespace verge::measurement::test {

// The fake head of these tests is the library's image-less GeometricHead.
class FakeHead : public simulation::GeometricHead {
 public:
  FakeHead(HeadCalibration truth, std::uint64_t seed)
      : simulation::GeometricHead(std::move(truth), HeadSpec::EuroHead(), seed, 0.03) {}
};

// The synthetic detector of a fixed point in the head frame through the fake's truth.
inline SyntheticDetector PointDetector(const FakeHead& head, const Vec3& p_in_head, double sigma_px,
                                       std::uint64_t seed) {
  return SyntheticDetector([&head, p_in_head](Side s) { return head.TruePixel(p_in_head, s); },
                           sigma_px, seed, head.truth().left.width, head.truth().left.height);
}

// Three crosses spaced `spacing` along head y through p_centre (head frame).
inline SyntheticCrossDetector CrossesDetector(const FakeHead& head, const Vec3& p_centre,
                                              double spacing, double sigma_px, std::uint64_t seed) {
  return SyntheticCrossDetector(
      [&head, p_centre, spacing](Side s) -> std::optional<std::array<Vec2, 3>> {
        std::array<Vec2, 3> px;
        // Increasing image x = decreasing head y for a forward-looking camera.
        for (int k = 0; k < 3; ++k) {
          const auto p = head.TruePixel(p_centre + Vec3(0, spacing * (1 - k), 0), s);
          if (!p) return std::nullopt;
          px[k] = *p;
        }
        return px;
      },
      sigma_px, seed);
}

}  // namespace verge::measurement::test
