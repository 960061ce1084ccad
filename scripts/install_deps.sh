#!/usr/bin/env bash
# Installs, by Debian package name and only where missing, everything that verge's
# build, tests and tools need on Debian 12 (bookworm), and selects the reference LAPACK
# (below; VERGE_KEEP_LAPACK=1 leaves the system's choice). Idempotent; needs root or sudo.
#   scripts/install_deps.sh      what the build, the tests and the quick start need
#   scripts/install_deps.sh ci   also clang and its sanitizer/libFuzzer runtimes, for the
#                                sanitizer build and the fuzzers (scripts/sanitize.sh --clang,
#                                scripts/fuzz.sh, .ci/run)
#   scripts/install_deps.sh ros  also Debian's ROS 1 packages for src/ros (verge_node,
#                                verge_sim_node, the roscore integration test; docs/ros.md)
#   scripts/install_deps.sh ci ros  both, in one apt transaction (.ci/run)
set -euo pipefail
want_ci=0
want_ros=0
for mode in "$@"; do
  case "$mode" in
    ci) want_ci=1 ;;
    ros) want_ros=1 ;;
    *) echo "usage: scripts/install_deps.sh [ci] [ros]" >&2; exit 2 ;;
  esac
done

PACKAGES=(
  # toolchain
  build-essential cmake ninja-build pkg-config git ccache
  # libraries named by the design card
  libassimp-dev      # CAD import
  libcgal-dev        # surface mesh, AABB tree
  libeigen3-dev      # linear algebra
  libopencv-dev      # images, calibration, triangulation
  libceres-dev       # pose solver and covariance
  liblapack3         # the reference LAPACK, for OpenCV's calibrations (see below)
  libflann-dev       # junction neighbourhood index
  # small helpers
  nlohmann-json3-dev # JSON I/O
  libcli11-dev       # command line parsing (cli only)
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev
  assimp-testmodels  # real CAD files nobody here wrote (tests read /usr/share/assimp/models)
  visp-images-data   # real camera images (mbt/cube) for the junction detector
  # tooling (clang-format: the format check of .ci/run)
  clang-format
)
if [ "$want_ci" = 1 ]; then
  # clang 14 with compiler-rt: ASan/UBSan/LSan runtimes and libFuzzer
  # (libclang_rt.fuzzer*.a): libclang-rt-14-dev, which clang-14 does not depend on.
  PACKAGES+=(clang libclang-rt-14-dev)
fi
if [ "$want_ros" = 1 ]; then
  # ROS 1 (Noetic sources) under Debian names: roscore, roscpp, tf2, message_filters, the
  # message headers, rosbag and rospy for the integration test (/usr/bin/python3).
  PACKAGES+=(ros-core libroscpp-dev libtf2-ros-dev libtf2-geometry-msgs-dev
             libgeometry-msgs-dev libsensor-msgs-dev libnav-msgs-dev libstd-msgs-dev
             libstd-srvs-dev libmessage-filters-dev python3-rosbag python3-rospy
             python3-tf2-ros python3-geometry-msgs python3-std-srvs python3-yaml)
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install_deps: all ${#PACKAGES[@]} packages present" >&2
else
  echo "install_deps: installing ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
fi

# OpenCV's calibrations and triangulation call the system's liblapack.so.3. libceres3
# pulls in ATLAS, whose LAPACK has the higher alternative priority and gives results whose
# last bits follow what the calling thread ran before, so a bench's figures would depend on
# its thread count and shard split. The reference LAPACK gives the same bits every time
# (docs/reliability.md "Determinism"; `verge bench` warns while ATLAS's is selected).
if [ "${VERGE_KEEP_LAPACK:-0}" != 1 ]; then
  triplet=$(dpkg-architecture -qDEB_HOST_MULTIARCH 2>/dev/null || gcc -print-multiarch)
  name="liblapack.so.3-$triplet"
  reference="/usr/lib/$triplet/lapack/liblapack.so.3"
  current=$(update-alternatives --query "$name" 2>/dev/null | awk '/^Value:/ {print $2}' || true)
  if [ -e "$reference" ] && [ -n "$current" ] && [ "$current" != "$reference" ]; then
    echo "install_deps: selecting the reference LAPACK for $name ($current before;" \
         "VERGE_KEEP_LAPACK=1 keeps it)" >&2
    $SUDO update-alternatives --set "$name" "$reference" >&2
  fi
fi
