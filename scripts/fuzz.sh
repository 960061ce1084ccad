#!/usr/bin/env bash
# Fuzzing (docs/reliability.md): builds the libFuzzer harnesses of tests/fuzz with clang
# (-fsanitize=fuzzer,address,undefined) in BUILD_DIR (default build-fuzz), makes the seed
# corpora, replays every regression input of tests/fuzz/regressions/<fuzzer>/, then runs each
# harness for FUZZ_TIME seconds (default 60).
#   scripts/fuzz.sh                 regressions + a 60 s run of every harness
#   scripts/fuzz.sh --regressions   regressions only
#   FUZZ_TIME=600 scripts/fuzz.sh   longer runs; the corpus in BUILD_DIR/fuzz-corpus grows
#   BUILD_DIR=build-san FUZZ_TIME=20 scripts/fuzz.sh
#                                   CI (.ci/run): the harnesses of the clang build that
#                                   scripts/sanitize.sh --clang made (tests included), 20 s each
# A BUILD_DIR that is already configured keeps its options (VERGE_FUZZ is forced on); a new
# one is configured with clang, RelWithDebInfo (-O2 -g), without tests, CLI and benchmarks.
# Exit status: 0 when no regression input and no run found a crash, leak, hang (-timeout),
# OOM (-rss_limit_mb) or an exception other than verge::Error; 1 otherwise (the inputs are
# saved in BUILD_DIR/fuzz-artifacts/).
set -euo pipefail
cd "$(dirname "$0")/.."
root="$(pwd)"
BUILD_DIR="${BUILD_DIR:-build-fuzz}"
FUZZ_TIME="${FUZZ_TIME:-60}"
JOBS="${JOBS:-$(nproc)}"
RSS_LIMIT_MB="${RSS_LIMIT_MB:-2048}"
mode="${1:-all}"
case "$mode" in all | --regressions) ;; *) echo "usage: scripts/fuzz.sh [--regressions]" >&2; exit 2 ;; esac

command -v clang++ >/dev/null || { echo "fuzz.sh: clang++ not found (apt-get install clang)" >&2; exit 1; }
# Configured every time (cheap): tests/fuzz/CMakeLists.txt adds a harness only when the
# module it fuzzes exists, which a stale configuration would not notice.
if [ -f "$BUILD_DIR/CMakeCache.txt" ]; then
  # Keep the directory's own options (build-san also builds the tests; scripts/sanitize.sh
  # --clang). A directory configured with GCC stops here: VERGE_FUZZ needs clang.
  cmake -S . -B "$BUILD_DIR" -DVERGE_FUZZ=ON >/dev/null
else
  CC=clang CXX=clang++ cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DVERGE_FUZZ=ON -DVERGE_BUILD_TESTS=OFF -DVERGE_BUILD_BENCHMARKS=OFF -DVERGE_BUILD_CLI=OFF >/dev/null
fi
cmake --build "$BUILD_DIR" -j "$JOBS" --target verge_fuzzers

corpus="$BUILD_DIR/fuzz-corpus"
artifacts="$BUILD_DIR/fuzz-artifacts"
logs="$BUILD_DIR/fuzz-logs"
mkdir -p "$corpus" "$artifacts" "$logs"
bash tests/fuzz/make_corpus.sh "$corpus" >/dev/null
# Quieter logs: OpenCV's decoders report every malformed input.
export OPENCV_LOG_LEVEL=SILENT
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"

failed=0
summary=""
# Every harness of tests/fuzz must have been built: a harness skipped by the configuration
# would otherwise pass silently.
for src in tests/fuzz/*_fuzzer.cpp; do
  exe="$BUILD_DIR/fuzz/$(basename "$src" .cpp)"
  if [ ! -x "$exe" ]; then
    summary+="$(basename "$src" .cpp): NOT BUILT ($exe missing)"$'\n'
    failed=1
  fi
done
for exe in "$BUILD_DIR"/fuzz/*_fuzzer; do
  [ -x "$exe" ] || continue
  name="$(basename "$exe" _fuzzer)"
  rm -f "$artifacts/$name-"*  # only this run's findings are reported
  # Harness-specific libFuzzer timeout: the isolated import has its own wall-clock limit.
  timeout_s=10
  [ "$name" = import ] && timeout_s=30
  common=(-rss_limit_mb="$RSS_LIMIT_MB" -timeout="$timeout_s")
  reg="tests/fuzz/regressions/$name"
  if [ -d "$reg" ] && [ -n "$(ls -A "$reg")" ]; then
    if "$exe" "${common[@]}" "$reg"/* >"$logs/$name-regressions.log" 2>&1; then
      summary+="$name: $(ls "$reg" | wc -l) regression inputs pass"$'\n'
    else
      summary+="$name: REGRESSION FAILED (see $logs/$name-regressions.log)"$'\n'
      tail -n 30 "$logs/$name-regressions.log" >&2
      failed=1
    fi
  fi
  [ "$mode" = --regressions ] && continue
  mkdir -p "$corpus/$name"
  set +e
  "$exe" "${common[@]}" -max_total_time="$FUZZ_TIME" -print_final_stats=1 \
    -artifact_prefix="$artifacts/$name-" "$corpus/$name" >"$logs/$name.log" 2>&1
  rc=$?
  set -e
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$logs/$name.log" | grep -o '[0-9]*$' || echo "?")
  cov=$(grep -o 'cov: [0-9]*' "$logs/$name.log" | tail -n 1 || true)
  if [ "$rc" -eq 0 ]; then
    summary+="$name: ${FUZZ_TIME} s, $runs executions, $cov, corpus $(ls "$corpus/$name" | wc -l) files: ok"$'\n'
  else
    summary+="$name: FAILED (exit $rc) after $runs executions; input in $artifacts, log $logs/$name.log"$'\n'
    grep -m 5 -E 'ERROR|exception other|accepted an invalid|SUMMARY' "$logs/$name.log" >&2 || true
    # The input itself, so that a finding on a CI machine can be reproduced from its log
    # (base64 -d > file; then: $exe file).
    for a in "$artifacts/$name-"*; do
      [ -f "$a" ] || continue
      echo "fuzz.sh: $(basename "$a") ($(wc -c <"$a") bytes), base64:" >&2
      head -c 4096 "$a" | base64 >&2
    done
    failed=1
  fi
done
printf '%s' "$summary"
exit "$failed"
