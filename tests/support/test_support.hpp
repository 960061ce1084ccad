// Shared test helpers: named tolerances, pose matchers, seeds and dataset paths.
#pragma once

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdint>
#include <string>

#include "verge/common/geometry.hpp"

namespace verge::test {

// Path of a bundled dataset file, e.g. DatasetPath("mockup/mockup.obj").
std::string DatasetPath(const std::string& relative);
// Folder of Debian's assimp-testmodels (/usr/share/assimp/models).
std::string AssimpModelsDir();
// A fresh empty temporary directory for one test.
std::string MakeTempDir(const std::string& tag);
// Writes `text` as `file_name` in a fresh temporary directory beside a copy of the mockup's
// nominal camera as cam.yaml (for scene and robot files that name it); returns the path.
std::string WriteBesideNominalCamera(const std::string& tag, const std::string& file_name,
                                     const std::string& text);

// The seed of Monte Carlo tests: VERGE_TEST_SEED from the environment, or `fallback`.
// Tests print it on failure (SCOPED_TRACE(SeedTrace(seed))) so a failure can be replayed.
std::uint64_t TestSeed(std::uint64_t fallback);
std::string SeedTrace(std::uint64_t seed);

MATCHER_P2(IsNearPose, expected, tol_m_rad,
           "is within the translation and rotation tolerance of the expected pose") {
  const PoseError e = PoseDifference(arg, expected);
  *result_listener << "translation error " << e.translation_m << " m, rotation error "
                   << e.rotation_rad << " rad";
  return e.translation_m <= tol_m_rad.first && e.rotation_rad <= tol_m_rad.second;
}

MATCHER_P2(IsNearVector, expected, tol, "is near (max-abs)") {
  const double err = (arg - expected).cwiseAbs().maxCoeff();
  *result_listener << "max abs difference " << err;
  return err <= tol;
}

}  // namespace verge::test
