// Degrees and radians: RadToDecimalDeg gives back the decimal degrees an option was set from.
#include "verge/common/units.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace verge {
namespace {

// Every value with two decimals in [-180, 180] (a flag or file value such as 0.45 or 30)
// comes back exactly through DegToRad and RadToDecimalDeg; RadToDeg alone misses some of
// them by an ulp (0.45 and 30 among them), which would change what a report prints.
TEST(Units, RadToDecimalDegGivesBackTheDecimalDegrees) {
  int exact = 0, plain_misses = 0;
  for (int k = -18000; k <= 18000; ++k) {
    const double deg = k / 100.0;
    exact += RadToDecimalDeg(DegToRad(deg)) == deg;
    plain_misses += RadToDeg(DegToRad(deg)) != deg;
  }
  EXPECT_EQ(exact, 36001);
  EXPECT_GT(plain_misses, 0);
  EXPECT_EQ(RadToDecimalDeg(DegToRad(0.45)), 0.45);
  EXPECT_EQ(RadToDecimalDeg(DegToRad(30.0)), 30.0);
  // An angle that is no decimal value keeps 15 significant digits.
  EXPECT_NEAR(RadToDecimalDeg(1.0), 57.2957795130823, 1e-13);
}

}  // namespace
}  // namespace verge
