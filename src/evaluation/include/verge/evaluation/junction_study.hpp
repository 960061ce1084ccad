// The single-junction study: the paper's experiments of section IV (`verge bench --paper`).
//  * Fig. 8: error against the initial misalignment (yaw) of the LEFT camera, -1.5..1.5 deg,
//    all other imperfections off (the paper's theoretical case), for the verging loop
//    (head calibrated as its user calibrates it, user_calibration.hpp: section II.B, which
//    absorbs the yaw into the vergence zero, then the camera mounts) and for
//    photogrammetry by formula (1) with calibrated intrinsics (cv::calibrateCamera) and
//    pan/tilt zeros from the hard stops; also the stronger baseline, full stereo
//    calibration (cv::stereoCalibrate) + triangulation.
//  * The table of section IV: error in % of the distance at about 1 m and >= 3 m (and 2 m),
//    with the scene's realistic imperfections, against the paper's figures (verging ~10 %
//    at 1 m, ~5 % at >= 3 m; photogrammetry ~20 %) and the physical limit
//    (measurement::DepthSigmaLimit).
// Junctions: the CAD junctions detectable from a few robot poses of the scene (the scene's
// robot pose turned in steps of 45 deg), binned by distance. The head's pose is known (the
// paper measured it with a theodolite), so the loop starts from the true prediction.
// Each setting (misalignment, or repeat of the table) gets its own rig and the seed
// DeriveSeed(seed, setting): the result does not depend on the thread count.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "verge/common/geometry.hpp"
#include "verge/common/log.hpp"
#include "verge/simulation/simulation_rig.hpp"

namespace verge::evaluation {

struct PaperOptions {
  std::string scene_path;
  std::uint64_t seed = 1;
  int threads = 0;  // 0 = all cores
  bool rendered =
      false;  // rendered images + CAD junction tracker instead of the synthetic detector
  std::vector<double> misalignments_deg{-1.5, -1.25, -1.0, -0.75, -0.5, -0.25, 0.0,
                                        0.25, 0.5,   0.75, 1.0,   1.25, 1.5};
  int junctions_per_bin = 6;  // per distance bin (~1 m, ~2 m, >= 3 m)
  int table_repeats = 4;      // independent rigs (calibration + noise) for the table
  // "rig": each method calibrated as its user would (above); "truth": both given the true
  // head (separates the calibration's error from the measurement's). A setting whose "rig"
  // calibration fails is not measured: its measurements have status kCalibrationFailed.
  std::string head_calibration = "rig";
  // Where the calibration rig puts its checkerboard and three-crosses plate.
  simulation::RigOptions rig;
  ProgressCallback progress;
  Logger logger;
  void Validate() const;
};

// One single-junction measurement.
struct PaperMeasurement {
  std::string experiment;  // "fig8" or "table"
  int setting = 0;         // misalignment index (fig8) or repeat (table)
  double misalignment_deg = 0.0;
  std::string method;  // "verging", "photogrammetry" (formula 1), "triangulation"
  int junction_id = -1;
  double distance_m = 0.0;  // true range from the head origin
  bool ok = false;
  std::string status;          // OK, the measurer's status, or kCalibrationFailed (not measured)
  double error_m = 0.0;        // |p_est - p_true| (head frame)
  double range_error_m = 0.0;  // |p_est| - |p_true| (signed)
  double error_percent() const { return 100.0 * error_m / distance_m; }
  double head_time_s = 0.0;
};

struct PaperBin {
  std::string label;  // "~1 m", "~2 m", ">=3 m"
  double lo_m = 0, hi_m = 0;
};

struct PaperResult {
  PaperOptions options;
  std::vector<PaperBin> bins;
  std::vector<PaperMeasurement> measurements;
  double baseline_m = 0.18, focal_px = 800, vergence_resolution_rad = 0, centring_px = 0.1;
  double wall_time_s = 0.0;
};

PaperResult RunPaper(const PaperOptions& options);
// Mean error (%) of `method` in `experiment` over the OK measurements matching the filter
// (misalignment index, or -1 for all; distance bin [lo, hi)); NaN when there are none.
double MeanErrorPercent(const PaperResult& r, const std::string& experiment,
                        const std::string& method, int setting, double lo_m, double hi_m,
                        int* count = nullptr);
// The paper's figures (section IV) for a bin label; NaN where the paper gives none.
struct PaperClaim {
  double verging_percent, photogrammetry_percent;
};
PaperClaim ClaimFor(const std::string& label);
// The 1-sigma depth limit (encoder quantisation + centring noise, DepthSigmaLimit) at
// `distance_m`, in % of the distance, for the result's head.
double LimitPercent(const PaperResult& r, double distance_m);

}  // namespace verge::evaluation
