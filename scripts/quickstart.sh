#!/usr/bin/env bash
# The README's quick start. On a fresh Debian 12 machine:
#   scripts/quickstart.sh         install what is missing, build (Release), calibrate the
#                                 simulated head as a real one is calibrated, then localise
#                                 along the bundled mockup walk with that calibration
#   scripts/quickstart.sh test    install what is missing, build (Release), run the whole
#                                 test suite with ctest
# BUILD_DIR (default: build) and JOBS (default: nproc) may be set in the environment.
set -euo pipefail
cd "$(dirname "$0")/.."
mode="${1:-run}"
BUILD_DIR="${BUILD_DIR:-build}"
JOBS="${JOBS:-$(nproc)}"

bash scripts/install_deps.sh
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build "$BUILD_DIR" -j "$JOBS"

case "$mode" in
  run)
    # Cameras (checkerboards), head (hard stops, three crosses) and camera mounts, on
    # rendered images of the simulated head (docs/measurement.md, "verge calibrate").
    "$BUILD_DIR/bin/verge" calibrate --out "$BUILD_DIR/calibration"
    "$BUILD_DIR/bin/verge" localize --head-calibration "$BUILD_DIR/calibration/head.json" \
      --out "$BUILD_DIR/walk_estimate.tum" --truth-out "$BUILD_DIR/walk_truth.tum" \
      --plot "$BUILD_DIR/walk_top_view.png"
    ;;
  test)
    ctest --test-dir "$BUILD_DIR" --output-on-failure -j "$JOBS"
    ;;
  *)
    echo "usage: scripts/quickstart.sh [run|test]" >&2
    exit 2
    ;;
esac
