#include "verge/common/random.hpp"

#include <cmath>

namespace verge {

namespace {
// Uniform in (0, 1) from 53 random bits; never returns 0.
double Unit(Rng& rng) {
  return (static_cast<double>(rng() >> 11) + 0.5) * (1.0 / 9007199254740992.0);
}
}  // namespace

double StandardNormal(Rng& rng) {
  const double u1 = Unit(rng);
  const double u2 = Unit(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * 3.14159265358979323846 * u2);
}

double Uniform(Rng& rng, double lo, double hi) { return lo + (hi - lo) * Unit(rng); }

}  // namespace verge
