// A simulation scene: which CAD model, the head, the nominal cameras the software is told
// about, the imperfections of the real (simulated) head, rendering options and the seed.
// File format: JSON, documented in docs/formats.md ("Scene file").
// Degrees in the file, radians in the structs.
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include "verge/cad/import.hpp"
#include "verge/common/camera.hpp"
#include "verge/common/geometry.hpp"
#include "verge/localization/model_tolerance.hpp"
#include "verge/measurement/head_driver.hpp"
#include "verge/measurement/kinematics.hpp"
#include "verge/simulation/as_built.hpp"
#include "verge/simulation/renderer.hpp"

namespace verge::simulation {

// How one real camera differs from its nominal model (the imperfections the paper studies).
struct CameraImperfection {
  // Mounting misalignment on the vergence axis (yaw, pitch, roll) in DEGREES, as in the
  // file (TrueCalibration converts to HeadGeometry's radians); see MountRotation. The paper
  // studies up to 1.5 deg.
  Vec3 mount_ypr_deg = Vec3::Zero();
  Vec3 mount_offset_m = Vec3::Zero();       // optical centre offset in the verge frame
  double focal_scale = 1.0;                 // true fx, fy = nominal * focal_scale
  Vec2 principal_offset_px = Vec2::Zero();  // true (cx, cy) = nominal + offset
  std::array<double, 5> distortion{};       // TRUE distortion (k1, k2, p1, p2, k3)
  void Validate(const std::string& what) const;
};

// The true intrinsics of a camera with nominal intrinsics `nominal` and imperfection `imp`.
CameraIntrinsics TrueIntrinsics(const CameraIntrinsics& nominal, const CameraImperfection& imp);
// The real head: nominal geometry plus mount misalignments and offsets, joint zeros
// (encoder = true + joint_zero) and true intrinsics.
measurement::HeadCalibration TrueCalibration(const measurement::HeadCalibration& nominal,
                                             const CameraImperfection& left,
                                             const CameraImperfection& right,
                                             const measurement::JointVector& joint_zero);

// Mechanics of the simulated head beyond Table 1.
struct HeadMechanics {
  double settle_time_s = 0.02;              // after every motion that moved a joint
  double hard_stop_margin_rad = 0.0349066;  // hard stops this far beyond the soft limits (2 deg)
  double seek_velocity_fraction = 0.1;      // SeekHardStop drives at this fraction of v_max
  void Validate(const std::string& what) const;
};

struct Scene {
  std::string source;      // the scene file ("" when built in code)
  std::string model_path;  // CAD file, resolved relative to the scene file
  cad::LengthUnit unit = cad::LengthUnit::kMetre;
  measurement::HeadSpec spec = measurement::HeadSpec::EuroHead();
  HeadMechanics mechanics;
  measurement::HeadCalibration
      nominal;  // what the software is told (ideal geometry, nominal cameras)
  measurement::HeadCalibration truth;  // the real head = nominal + imperfections + joint zeros
  CameraImperfection left, right;      // as given in the file
  measurement::JointVector joint_zero =
      measurement::JointVector::Zero();  // as given in the file (rad)
  RenderOptions render;
  double centring_noise_px = 0.1;  // expected centring noise of a junction tracker (px)
  std::uint64_t seed = 1;
  Pose3 world_T_robot = Pose3::Identity();  // default robot pose (for `verge simulate`)
  // What the software is told of the CAD's accuracy (the robot half, "model_tolerance").
  localization::ModelTolerance model_tolerance;
  // How the simulated world departs from the CAD model ("as_built"; exact when absent).
  AsBuiltSpec as_built;

  // A copy with different imperfections (for benchmarks); recomputes truth.
  Scene WithImperfections(const CameraImperfection& left, const CameraImperfection& right,
                          const measurement::JointVector& joint_zero) const;
  // Recomputes truth from nominal + left/right/joint_zero (call after editing them).
  void UpdateTruth();
  // Throws verge::Error naming the scene and the bad value.
  void Validate() const;
};

// Reads a scene file. Throws verge::Error naming the file and the field (JSON pointer) on
// any missing, malformed or unknown field; camera YAML files are read relative to it.
Scene LoadScene(const std::string& path);
// Writes `scene` as a scene file (cameras inline, the model path relative to `path`).
void SaveScene(const std::string& path, const Scene& scene);

}  // namespace verge::simulation
