// The structure as built: how the simulated world departs from the CAD model the software
// reads. A part (cad::Model::parts) may be shifted and turned about its centroid, or be
// missing; boxes the model does not hold may stand in the world. The software still reads
// the CAD file; only the simulator renders and measures the as-built world.
// File format: the scene's "as_built" object (docs/formats.md, "Scene file").
// Degrees in the file, radians in the structs.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "verge/cad/mesh.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/geometry.hpp"
#include "verge/localization/junction_map.hpp"

namespace verge::simulation {

// One part's departure from the CAD: p_as_built = c + Exp(rotation) (p - c) + shift, with c
// the part's centroid (cad::ModelPart::centroid), world frame.
struct PartDeviation {
  int part = -1;                     // cad::ModelPart::id
  Vec3 shift_m = Vec3::Zero();       // metres, world frame
  Vec3 rotation_rad = Vec3::Zero();  // rotation vector about the centroid, world frame
  bool missing = false;              // the part is not in the world at all
};

// A box standing in the world that the CAD model does not hold (a pipe, a bracket, a crate).
struct ExtraBox {
  Vec3 min_m = Vec3::Zero();  // axis-aligned, world frame, metres
  Vec3 max_m = Vec3::Zero();
};

struct AsBuiltSpec {
  // Every part drawn independently: shift ~ N(0, sigma^2 I) per axis, rotation vector
  // ~ N(0, sigma^2 I) about its centroid. 0 = exact.
  double part_shift_sigma_m = 0.0;
  double part_rotation_sigma_rad = 0.0;
  std::uint64_t seed = 1;  // the draws' stream
  // Listed deviations: replace the drawn deviation of their part.
  std::vector<PartDeviation> parts;
  std::vector<ExtraBox> extra;
  // The largest sigmas (beyond them a part is not "as built" from its drawing but elsewhere).
  static constexpr double kMaxShiftSigmaM = 0.5;
  static constexpr double kMaxRotationSigmaRad = 0.5;
  // True when the world is the CAD model (nothing drawn, listed or added).
  bool exact() const {
    return part_shift_sigma_m == 0.0 && part_rotation_sigma_rad == 0.0 && parts.empty() &&
           extra.empty();
  }
  // Throws verge::Error naming `what` and the bad value (negative sigma, non-finite
  // numbers, an empty or inverted box, a part listed twice).
  void Validate(const std::string& what) const;
};

// The as-built world of one draw: what the simulator renders and measures.
struct AsBuiltWorld {
  std::vector<PartDeviation> deviations;          // one per CAD part, in part order (the truth)
  std::shared_ptr<const cad::TriangleMesh> mesh;  // CAD mesh, parts moved, dropped, added
  // The CAD junctions where they really are (same ids; junctions of missing parts are
  // absent), visibility by ray casts on `mesh`.
  std::shared_ptr<const localization::JunctionMap> map;
  // The true world position of CAD junction `id`; false when it is missing from the world.
  bool TruePosition(int junction_id, Vec3* p_in_world) const;
};

// Draws `spec` over `model`'s parts (spec.seed) and builds the world. Throws verge::Error
// when a listed part does not exist in the model.
AsBuiltWorld MakeAsBuiltWorld(const cad::Model& model, const AsBuiltSpec& spec);

// Where a CAD junction is in the world given the parts' deviations: the mean of its parts'
// motions (cad::Junction::parts), or nothing when every one of its parts is missing.
bool AsBuiltPosition(const cad::Model& model, const std::vector<PartDeviation>& deviations,
                     int junction_id, Vec3* p_in_world);

}  // namespace verge::simulation
