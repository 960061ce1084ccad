// Units: the code works in metres and radians; degrees appear only at the edges
// (files, command line, printed reports).
#pragma once

namespace verge {

constexpr double kPi = 3.14159265358979323846;
constexpr double DegToRad(double deg) { return deg * kPi / 180.0; }
constexpr double RadToDeg(double rad) { return rad * 180.0 / kPi; }

}  // namespace verge
