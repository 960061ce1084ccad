#!/usr/bin/env bash
# Sanitizer build (docs/reliability.md): the whole project and its test suite built with
# AddressSanitizer + UndefinedBehaviorSanitizer, then ctest with leak detection on. Tests
# labelled "slow" are skipped unless SANITIZE_ALL=1. The ROS 1 nodes and the `verge` command
# are not built here (verge::ros_core and its tests are; the command's file readers are
# library code): .ci/run tests both in the Release build. System libraries (assimp, OpenCV, CGAL's GMP, Ceres) are not
# instrumented: errors inside them are found only where they touch verge's memory.
#   scripts/sanitize.sh            the system compiler (GCC 12), VERGE_SANITIZE=ON, -O1 -g1,
#                                  in BUILD_DIR (default build-asan)
#   scripts/sanitize.sh --clang    clang 14, VERGE_FUZZ=ON (ASan + UBSan + libFuzzer's
#                                  coverage instrumentation, which is inert without
#                                  libFuzzer's main) with the tests, -O1 -gline-tables-only,
#                                  in BUILD_DIR (default build-san): one build gives both
#                                  this test run and the harnesses of scripts/fuzz.sh (CI)
#   scripts/sanitize.sh -R cad     extra arguments go to ctest
# Exit status: ctest's (non-zero when a test fails or a sanitizer reports anything).
set -euo pipefail
cd "$(dirname "$0")/.."
compiler=system
if [ "${1:-}" = --clang ]; then
  compiler=clang
  shift
fi
JOBS="${JOBS:-$(nproc)}"
if [ "$compiler" = clang ]; then
  BUILD_DIR="${BUILD_DIR:-build-san}"
  command -v clang++ >/dev/null ||
    { echo "sanitize.sh: clang++ not found (scripts/install_deps.sh ci)" >&2; exit 1; }
  CC=clang CXX=clang++ cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only -DNDEBUG" \
    -DVERGE_FUZZ=ON -DVERGE_BUILD_TESTS=ON -DVERGE_BUILD_BENCHMARKS=OFF -DVERGE_BUILD_CLI=OFF \
    -DVERGE_BUILD_ROS=OFF
else
  BUILD_DIR="${BUILD_DIR:-build-asan}"
  cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
    -DVERGE_SANITIZE=ON -DVERGE_BUILD_TESTS=ON -DVERGE_BUILD_BENCHMARKS=OFF -DVERGE_BUILD_CLI=OFF \
    -DVERGE_BUILD_ROS=OFF
fi
cmake --build "$BUILD_DIR" -j "$JOBS"

supp="$(pwd)/tests/fuzz/sanitizer"
# Leaks are errors; the suppressions cover only one-time allocations inside uninstrumented
# system libraries (see the file). The isolated CAD import forks: its child exits with
# _exit, so LeakSanitizer runs only in the parent. allocator_may_return_null: an allocation
# the system refuses fails as it does without ASan (std::bad_alloc, cv::Exception), so that
# the tests of huge-allocation inputs see what users see instead of an ASan abort;
# max_allocation_size_mb: refuse single allocations over 4 GiB at once (a 16 GiB request
# otherwise takes minutes of shadow-memory work under ASan).
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=1:max_allocation_size_mb=4096:strict_string_checks=1:check_initialization_order=1}"
export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$supp/lsan.supp:print_suppressions=0}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1:suppressions=$supp/ubsan.supp}"
export OPENCV_LOG_LEVEL=ERROR
label_args=(-LE slow)
[ "${SANITIZE_ALL:-0}" = 1 ] && label_args=()
# Import.OutOfMemoryFileHitsTheMemoryLimit cannot hold under ASan, with either compiler:
# ASan's throwing operator new aborts on a refused allocation ("AddressSanitizer:
# out-of-memory ... in operator new[]") instead of throwing std::bad_alloc whatever
# allocator_may_return_null says, so the import child can never send its "memory limit"
# reply. The same file is in import_fuzzer's seed corpus (scripts/fuzz.sh), and
# Import.EveryInvalidFileIsAClearErrorInBoundedTime still imports it here.
excluded='Import\.OutOfMemoryFileHitsTheMemoryLimit'
# tests/sanitize_skip.txt lists, with the reason for each, the tests that repeat code paths
# the sanitized suite runs once (Monte Carlo statistics, whole-walk benchmarks, rendered
# runs beyond the first). They run in the Release suite; SANITIZE_ALL=1 runs them here too.
if [ "${SANITIZE_ALL:-0}" != 1 ]; then
  skip=$(sed -e 's/#.*//' -e 's/[[:space:]]*$//' -e '/^$/d' tests/sanitize_skip.txt | paste -sd '|')
  [ -z "$skip" ] || excluded="$excluded|$skip"
fi
exclude_args=(-E "^($excluded)\$")
ctest --test-dir "$BUILD_DIR" --output-on-failure -j "$JOBS" "${label_args[@]}" "${exclude_args[@]}" "$@"
