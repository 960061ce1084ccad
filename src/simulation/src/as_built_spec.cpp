// AsBuiltSpec::Validate: the checks of a scene's "as_built" object (as_built.hpp). The
// world it describes is built in as_built.cpp.
#include <cmath>
#include <set>

#include "verge/common/error.hpp"
#include "verge/common/units.hpp"
#include "verge/simulation/as_built.hpp"

namespace verge::simulation {

namespace {

// "(x, y, z)".
const Eigen::IOFormat kTriple(Eigen::StreamPrecision, Eigen::DontAlignCols, ", ", ", ", "", "", "(",
                              ")");

}  // namespace

void AsBuiltSpec::Validate(const std::string& what) const {
  VERGE_THROW_IF(
      !(std::isfinite(part_shift_sigma_m) && part_shift_sigma_m >= 0 &&
        part_shift_sigma_m <= AsBuiltSpec::kMaxShiftSigmaM),
      what << ": as_built part_shift_sigma_m " << part_shift_sigma_m << " must be in [0, 0.5] m");
  VERGE_THROW_IF(!(std::isfinite(part_rotation_sigma_rad) && part_rotation_sigma_rad >= 0 &&
                   part_rotation_sigma_rad <= AsBuiltSpec::kMaxRotationSigmaRad),
                 what << ": as_built part_rotation_sigma_deg " << RadToDeg(part_rotation_sigma_rad)
                      << " must be in [0, 0.5] rad ([0, 28.6] deg)");
  std::set<int> listed;
  for (size_t i = 0; i < parts.size(); ++i) {
    const PartDeviation& d = parts[i];
    VERGE_THROW_IF(d.part < 0,
                   what << ": as_built parts[" << i << "]: part id " << d.part << " must be >= 0");
    VERGE_THROW_IF(!AllFinite(d.shift_m) || !AllFinite(d.rotation_rad),
                   what << ": as_built part " << d.part << ": shift_m "
                        << d.shift_m.transpose().format(kTriple) << " and rotation "
                        << d.rotation_rad.transpose().format(kTriple) << " rad must be finite");
    VERGE_THROW_IF(!listed.insert(d.part).second,
                   what << ": as_built part " << d.part << " is listed twice");
  }
  for (size_t i = 0; i < extra.size(); ++i) {
    const ExtraBox& b = extra[i];
    VERGE_THROW_IF(!AllFinite(b.min_m) || !AllFinite(b.max_m),
                   what << ": as_built extra box " << i << ": min_m "
                        << b.min_m.transpose().format(kTriple) << " and max_m "
                        << b.max_m.transpose().format(kTriple) << " must be finite");
    for (int k = 0; k < 3; ++k) {
      const char axis = "xyz"[k];
      VERGE_THROW_IF(!(b.min_m[k] < b.max_m[k]), what << ": as_built extra box " << i << ": min_m "
                                                      << b.min_m[k] << " is not below max_m "
                                                      << b.max_m[k] << " on axis " << axis);
    }
  }
}

}  // namespace verge::simulation
