#include "verge/localization/survey.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <map>

#include "verge/common/error.hpp"
#include "verge/common/statistics.hpp"

namespace verge::localization {

void SurveyOptions::Validate() const {
  tolerance.Validate();
  VERGE_THROW_IF(tolerance.exact(),
                 "SurveyOptions.tolerance: a survey needs a model tolerance (the fixes' "
                 "model_tolerance), got the CAD taken as exact");
  VERGE_THROW_IF(!(flag_probability > 0.5 && flag_probability < 1),
                 "SurveyOptions.flag_probability must be in (0.5, 1), got " << flag_probability);
  VERGE_THROW_IF(min_unseen_visits < 1,
                 "SurveyOptions.min_unseen_visits must be >= 1, got " << min_unseen_visits);
}

int SurveySummary::flagged() const {
  return static_cast<int>(
      std::count_if(parts.begin(), parts.end(), [](const SurveyPart& p) { return p.flagged; }));
}

int SurveySummary::unseen() const {
  return static_cast<int>(
      std::count_if(parts.begin(), parts.end(), [](const SurveyPart& p) { return p.unseen; }));
}

namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

// The evidence on one part, in physical units (shift m, rotation rad), over the offset's
// components whose tolerance is not zero (a zero sigma holds that component at the design).
struct Evidence {
  MatrixXd information;  // the measurements' own: P^-1 - Q^-1, summed
  VectorXd vector;       // P^-1 x, summed
  SurveyPart part;
};

MatrixXd Symmetric(const MatrixXd& m) { return 0.5 * (m + m.transpose()); }

// The positive part of a symmetric matrix (rounding can leave P^-1 - Q^-1 slightly
// indefinite where a fix learnt nothing).
MatrixXd PositivePart(const MatrixXd& m) {
  const Eigen::SelfAdjointEigenSolver<MatrixXd> eig(Symmetric(m));
  return eig.eigenvectors() * eig.eigenvalues().cwiseMax(0.0).asDiagonal() *
         eig.eigenvectors().transpose();
}

// PoolSurvey over the fixes pointed to.
SurveySummary Pool(const std::vector<const LocalizationSummary*>& fixes, const JunctionMap& map,
                   const SurveyOptions& options) {
  options.Validate();
  Vec6 sigma6;
  sigma6 << Vec3::Constant(options.tolerance.part_shift_sigma_m),
      Vec3::Constant(options.tolerance.part_rotation_sigma_rad);
  std::vector<int> active;  // the offset's components with a tolerance
  for (int i = 0; i < 6; ++i)
    if (sigma6[i] > 0) active.push_back(i);
  const int n = static_cast<int>(active.size());
  const auto sub = [&](const Vec6& v) {
    VectorXd out(n);
    for (int i = 0; i < n; ++i) out[i] = v[active[i]];
    return out;
  };
  const auto sub_matrix = [&](const Mat6& m) {
    MatrixXd out(n, n);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) out(i, j) = m(active[i], active[j]);
    return out;
  };
  const VectorXd sigma = sub(sigma6);
  std::map<int, Evidence> by_part;
  SurveySummary out;
  const auto evidence = [&](int part) -> Evidence& {
    Evidence& e = by_part[part];
    if (e.information.size() == 0) {
      e.information = MatrixXd::Zero(n, n);
      e.vector = VectorXd::Zero(n);
      e.part.part = part;
    }
    return e;
  };
  for (const LocalizationSummary* fix_ptr : fixes) {
    const LocalizationSummary& fix = *fix_ptr;
    if (!fix.usable()) continue;
    ++out.fixes;
    for (const PartReport& r : fix.parts) {
      const VectorXd prior_sigma = sub(r.prior_sigma);
      if (!(prior_sigma.array() > 0).all()) continue;
      const Eigen::LDLT<MatrixXd> ldlt(Symmetric(sub_matrix(r.covariance)));
      if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().array() > 0).all()) continue;
      const MatrixXd posterior_information = ldlt.solve(MatrixXd::Identity(n, n));
      const MatrixXd prior_information =
          prior_sigma.cwiseAbs2().cwiseInverse().asDiagonal().toDenseMatrix();
      Evidence& e = evidence(r.part);
      e.information += PositivePart(posterior_information - prior_information);
      Vec6 x;
      x << r.shift_m, r.rotation_rad;
      e.vector += posterior_information * sub(x);
      ++e.part.fixes;
      e.part.junctions += r.junctions;
      e.part.displaced_fixes += r.displaced ? 1 : 0;
    }
    for (const JunctionReport& rep : fix.junctions) {
      if (!rep.missed()) continue;
      const MapJunction* j = map.Find(rep.junction_id);
      if (!j) continue;
      for (int part : j->parts) ++evidence(part).part.not_found;
    }
  }
  for (auto& [id, e] : by_part) {
    SurveyPart p = e.part;
    if (p.fixes == 0) {
      p.unseen = p.not_found >= options.min_unseen_visits;
      if (p.unseen) out.parts.push_back(p);
      continue;
    }
    // The departure test, whitened by the tolerance.
    const MatrixXd L = Symmetric(sigma.asDiagonal() * e.information * sigma.asDiagonal());
    const VectorXd w = sigma.cwiseProduct(e.vector);
    const Eigen::SelfAdjointEigenSolver<MatrixXd> eig(L);
    for (int j = 0; j < n; ++j) {
      const double l = eig.eigenvalues()(j);
      if (!(l > 1e-3)) continue;
      const double a = eig.eigenvectors().col(j).dot(w);
      p.chi2 += a * a / (l * (l + 1.0));
      ++p.dof;
    }
    p.flagged = p.dof > 0 && p.chi2 > ChiSquareQuantile(options.flag_probability, p.dof);
    // The pooled posterior, under the prior a displaced part gets when flagged.
    VectorXd prior_sigma = sigma;
    if (p.flagged)
      for (int i = 0; i < n; ++i)
        if (active[i] < 3) prior_sigma[i] *= ModelTolerance::kDisplacedShiftScale;
    const MatrixXd info =
        Symmetric(MatrixXd(prior_sigma.cwiseAbs2().cwiseInverse().asDiagonal()) + e.information);
    const Eigen::LDLT<MatrixXd> ldlt(info);
    const MatrixXd covariance = Symmetric(ldlt.solve(MatrixXd::Identity(n, n)));
    const VectorXd x = ldlt.solve(e.vector);
    Vec6 x6 = Vec6::Zero();
    p.covariance = Mat6::Zero();
    for (int i = 0; i < n; ++i) {
      x6[active[i]] = x[i];
      for (int j = 0; j < n; ++j) p.covariance(active[i], active[j]) = covariance(i, j);
    }
    p.shift_m = x6.head<3>();
    p.rotation_rad = x6.tail<3>();
    out.parts.push_back(p);
  }
  return out;
}

}  // namespace

SurveySummary PoolSurvey(const std::vector<LocalizationSummary>& fixes, const JunctionMap& map,
                         const SurveyOptions& options) {
  std::vector<const LocalizationSummary*> p;
  for (const LocalizationSummary& f : fixes) p.push_back(&f);
  return Pool(p, map, options);
}

SurveySummary PoolWalkSurvey(const WalkSummary& walk, const JunctionMap& map,
                             const SurveyOptions& options) {
  std::vector<const LocalizationSummary*> p;
  for (const StopResult& s : walk.stops) p.push_back(&s.fix);
  return Pool(p, map, options);
}

}  // namespace verge::localization
