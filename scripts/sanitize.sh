#!/usr/bin/env bash
# The whole test suite under AddressSanitizer + UndefinedBehaviorSanitizer (gcc):
#   scripts/sanitize.sh [ctest arguments]        e.g. scripts/sanitize.sh -L segmentation
# Builds into build-asan/ (-DPROSTASIM_SANITIZE=address,undefined, Release with -g) and runs ctest
# there; any ASan/LSan/UBSan report fails the test that caused it. Prints how long each part took.
# Heavy (a full build without ccache hits from the normal build, and a 2-4x slower suite): it is
# not part of CI. PROSTASIM_NICE (default 15) and PROSTASIM_JOBS (default 2) tune it.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${PROSTASIM_ASAN_BUILD_DIR:-build-asan}
JOBS=${PROSTASIM_JOBS:-2}
NICE=${PROSTASIM_NICE:-15}

start=$(date +%s)
if [ ! -f "$BUILD_DIR/CMakeCache.txt" ]; then
  cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release -DPROSTASIM_SANITIZE=address,undefined
fi
nice -n "$NICE" cmake --build "$BUILD_DIR" -j "$JOBS"
built=$(date +%s)
echo "sanitize: build took $((built - start)) s"

# Why these options: leaks are errors (LSan), UBSan stops at the first report, and the reports
# name the source line. gmsh's and CGAL's one-time allocations at exit are not ours to fix: the
# suppression file lists only such library frames.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=0:strict_string_checks=1:detect_stack_use_after_return=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$PWD/scripts/lsan_suppressions.txt:print_suppressions=0}
status=0
(cd "$BUILD_DIR" && nice -n "$NICE" ctest -j "$JOBS" --output-on-failure --timeout 3000 "$@") || status=$?
done_at=$(date +%s)
echo "sanitize: ctest took $((done_at - built)) s (exit $status); total $((done_at - start)) s"
exit $status
