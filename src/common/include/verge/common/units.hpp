// Units: the code works in metres and radians; degrees appear only at the edges
// (files, command line, printed reports).
#pragma once

namespace verge {

constexpr double kPi = 3.14159265358979323846;
constexpr double DegToRad(double deg) { return deg * kPi / 180.0; }
constexpr double RadToDeg(double rad) { return rad * 180.0 / kPi; }

// The decimal degrees of an angle given in radians: RadToDeg rounded to 15 significant
// digits. An angle set as DegToRad(x), x with at most 15 significant digits (a value from a
// file or the command line), gives x back exactly, where RadToDeg can be off by one ulp.
// For degree-valued reports and files, and for code that works in degrees.
double RadToDecimalDeg(double rad);

}  // namespace verge
