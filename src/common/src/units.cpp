#include "verge/common/units.hpp"

#include <cstdio>
#include <cstdlib>

namespace verge {

double RadToDecimalDeg(double rad) {
  char text[32];
  std::snprintf(text, sizeof text, "%.15g", RadToDeg(rad));
  return std::strtod(text, nullptr);
}

}  // namespace verge
