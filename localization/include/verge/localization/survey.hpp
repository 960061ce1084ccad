// The as-built survey: for every CAD part the fixes of a walk measured, its offset from the
// design pooled over the fixes, with a covariance, and a flag where it departs from the
// model's tolerance; and the parts whose junctions were looked for and never found.
//
// Each fix estimates the offset of every part it measured with the pose marginalised
// (PartReport): a posterior (x_i, P_i) under the prior N(0, Q_i) the fix put on it. What the
// fix's measurements alone say of the offset is the information P_i^-1 - Q_i^-1 and the
// vector P_i^-1 x_i. The survey adds those over the fixes and puts the prior back once.
// This treats the fixes' measurements of a part as independent given its offset, which
// they are up to the correlations a walk's tracked priors carry from stop to stop, and it
// keeps each part on its own (the cross-part correlation within a fix, through the pose,
// is dropped).
//
// The flag is the departure test of the pooled evidence against the tolerance: with u the
// offset whitened by the tolerance Q and (L, e) the data's whitened information and vector,
// chi2 = sum_j (v_j^T e)^2 / (l_j (l_j + 1)) over the eigenpairs (l_j, v_j) of L above
// 1e-3 (the directions measured), chi-square with that many dof while the part is within
// its tolerance. It is the chi2 of the data-only estimate L^-1 e against its predicted
// spread I + L^-1.
#pragma once

#include <vector>

#include "verge/common/geometry.hpp"
#include "verge/localization/junction_map.hpp"
#include "verge/localization/localizer.hpp"
#include "verge/localization/model_tolerance.hpp"
#include "verge/localization/sequence.hpp"

namespace verge::localization {

struct SurveyOptions {
  // The tolerance the fixes were made with (LocalizerOptions::model_tolerance); not exact.
  // A zero sigma (shifts only, say) holds that half of every offset at the design.
  ModelTolerance tolerance;
  // The flag: the pooled departure test beyond its quantile at this probability.
  double flag_probability = 0.99;
  // A part is reported unseen when at least this many of its junctions' visits ended
  // NOT_FOUND and none of its junctions was measured (a part that is missing, or hidden).
  int min_unseen_visits = 3;
  void Validate() const;  // throws verge::Error naming the field
};

struct SurveyPart {
  int part = -1;      // cad::ModelPart::id
  int fixes = 0;      // usable fixes that measured it
  int junctions = 0;  // its junction measurements over those fixes
  // Visits to its junctions that ended NOT_FOUND, and looks NOT_SEEN (usable fixes).
  int not_found = 0;
  int displaced_fixes = 0;  // fixes whose part test displaced it (PartReport::displaced)
  // Pooled offset and covariance (the prior: the tolerance, its shift widened by
  // ModelTolerance::kDisplacedShiftScale when flagged), world frame, metres and radians;
  // zero where the tolerance is zero.
  Vec3 shift_m = Vec3::Zero();
  Vec3 rotation_rad = Vec3::Zero();
  Mat6 covariance = Mat6::Identity();
  double chi2 = 0.0;     // pooled departure test (above)
  int dof = 0;           // directions measured
  bool flagged = false;  // chi2 beyond its flag_probability quantile
  bool unseen = false;   // looked for (min_unseen_visits) and never measured
};

struct SurveySummary {
  std::vector<SurveyPart> parts;  // measured or unseen, by part id
  int fixes = 0;                  // usable fixes pooled
  int flagged() const;
  int unseen() const;
};

// Pools the usable fixes (OK, DEGRADED) of `fixes`; NOT_FOUND visits (and NOT_SEEN looks) are
// attributed to the parts of their junction in `map` (MapJunction::parts). Throws
// verge::Error on invalid options.
SurveySummary PoolSurvey(const std::vector<LocalizationSummary>& fixes, const JunctionMap& map,
                         const SurveyOptions& options);
// The same over the fixes of a walk (RunWalk's stops).
SurveySummary PoolWalkSurvey(const WalkSummary& walk, const JunctionMap& map,
                             const SurveyOptions& options);

}  // namespace verge::localization
