// A robot file: what the localiser of a real robot is told about it. The CAD model of the
// structure and its unit, the head's nominal geometry and where it sits on the robot, the
// head's spec (Table 1: limits, encoder resolution, velocity, acceleration, frame time), the
// nominal cameras and the expected centring noise of junction tracking. It carries no
// simulator truth (no imperfections, joint zeros, rendering or seed).
// File format: JSON, documented in docs/formats.md ("Robot file"). A scene file
// (docs/formats.md "Scene file") is also a robot file: its simulated world's fields are
// skipped by name, and verge::simulation::LoadScene reads its robot half through
// LoadRobotConfig. Degrees in the file, radians in the struct.
#pragma once

#include <string>

#include "verge/cad/import.hpp"
#include "verge/localization/model_tolerance.hpp"
#include "verge/measurement/head_driver.hpp"
#include "verge/measurement/kinematics.hpp"

namespace verge::localization {

struct RobotConfig {
  std::string source;      // the robot file ("" when built in code)
  std::string model_path;  // CAD file, resolved relative to the robot file
  cad::LengthUnit unit = cad::LengthUnit::kMetre;
  measurement::HeadSpec spec = measurement::HeadSpec::EuroHead();
  // The nominal head: ideal geometry (joint zeros 0), robot_T_head and the nominal cameras.
  measurement::HeadCalibration nominal;
  double centring_noise_px = 0.1;  // expected centring noise of a junction tracker (px)
  // How far the structure may deviate from the CAD ("model_tolerance"; exact when absent).
  ModelTolerance model_tolerance;
};

// Reads a robot file (or a scene file as one). Throws verge::Error naming the file and the
// field (JSON pointer, e.g. /head/spec/min_deg) on any missing, malformed or unknown field;
// camera YAML files are read relative to it. The CAD model is not loaded (model_path is
// only resolved).
RobotConfig LoadRobotConfig(const std::string& path);

}  // namespace verge::localization
