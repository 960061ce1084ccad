// What in this process can make a result depend on more than its inputs and seeds.
//
// verge's own code is deterministic: every random draw takes a seed, parallel work is split
// by trial, and solvers keep their parameter blocks in one buffer (Ceres orders blocks by
// address). What it cannot control is the numerical libraries the process loaded; this
// names the ones known to break that, so a tool can say so next to its figures.
#pragma once

#include <string>

namespace verge {

// The resolved path (symbolic links followed) of the loaded shared library whose file name
// starts with `stem` (e.g. "liblapack.so"), or "" when none is loaded in this process or
// the platform cannot tell (non-Linux).
std::string LoadedLibraryPath(const std::string& stem);

// "" when nothing known to break bit-reproducibility is loaded; otherwise what it is, what
// it does and how to avoid it. The known case: ATLAS's LAPACK, Debian's default
// liblapack.so.3 once libceres is installed (libceres3 depends on libatlas3-base).
// OpenCV's calibrations (cv::calibrateCamera, cv::stereoCalibrate, cv::solvePnP) and
// cv::triangulatePoints call it, and its results move in their last bits with what the
// calling thread ran before: the same trial gives other last bits after another trial, so
// a bench's figures depend on its thread count and shard split (and a threshold downstream
// can turn last bits into another junction visited). The reference LAPACK (liblapack3)
// gives the same bits whatever ran before; scripts/install_deps.sh selects it.
std::string ReproducibilityWarning();

}  // namespace verge
