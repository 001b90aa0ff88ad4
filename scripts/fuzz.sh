#!/usr/bin/env bash
# Fuzzes every reader of user files with libFuzzer (clang, -fsanitize=fuzzer,address,undefined):
#   scripts/fuzz.sh [SECONDS [TARGET...]]      default: 600 s each, all targets, two at a time
# Builds the fuzz targets into build-fuzz/ (the tree compiled by clang with coverage and
# sanitizers), generates the seed corpus (tests/fuzz/make_corpus.py), then runs each target for
# SECONDS over build-fuzz/fuzz-work/<target> (new inputs land there) and the seeds. Crashes, leaks,
# UB reports and inputs slower than 10 s stop a target and are saved as
# build-fuzz/fuzz-work/<target>-crash-* / -leak-* / -timeout-*. Each target's final statistics
# (executions, coverage, corpus size) go to build-fuzz/fuzz-logs/<target>.log.
# Needs clang-14 and libclang-rt-14-dev (installed here when missing; not needed by the normal build).
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_EACH=${1:-600}
shift || true
BUILD_DIR=${PROSTASIM_FUZZ_BUILD_DIR:-build-fuzz}
JOBS=${PROSTASIM_JOBS:-2}
PARALLEL=${PROSTASIM_FUZZ_PARALLEL:-2}
NICE=${PROSTASIM_NICE:-15}

FUZZ_PACKAGES=(clang-14 libclang-rt-14-dev)
missing=()
for package in "${FUZZ_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" || missing+=("$package")
done
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

if [ ! -f "$BUILD_DIR/CMakeCache.txt" ]; then
  cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release -DPROSTASIM_FUZZ=ON \
    -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14
fi
nice -n "$NICE" cmake --build "$BUILD_DIR" -j "$JOBS" --target fuzz_targets
corpus=$BUILD_DIR/fuzz-corpus
/usr/bin/python3 tests/fuzz/make_corpus.py "$PWD" "${PROSTASIM_SHARED_DIR:-$PWD/../shared}" "$corpus"

targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  for binary in "$BUILD_DIR"/fuzz/fuzz_*; do targets+=("$(basename "$binary")"); done
fi
mkdir -p "$BUILD_DIR/fuzz-logs"
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
run_one() {
  local target=$1 work=$BUILD_DIR/fuzz-work/$1 regressions=tests/fuzz/regressions/$1
  mkdir -p "$work"
  local dirs=("$work" "$corpus/$target")
  [ -d "$regressions" ] && dirs+=("$regressions")
  echo "fuzz: $target for $SECONDS_EACH s"
  local status=0
  nice -n "$NICE" "$BUILD_DIR/fuzz/$target" -max_total_time="$SECONDS_EACH" -timeout=10 \
    -rss_limit_mb=2048 -max_len=65536 -print_final_stats=1 \
    -artifact_prefix="$work-" "${dirs[@]}" > "$BUILD_DIR/fuzz-logs/$target.log" 2>&1 || status=$?
  local stats
  stats=$(grep -E "^#[0-9]+.*(DONE|pulse|NEW|REDUCE)" "$BUILD_DIR/fuzz-logs/$target.log" | tail -n 1 || true)
  echo "fuzz: $target exit $status: $stats; corpus $(ls "$work" | wc -l) new files"
  return $status
}
status=0
running=0
for target in "${targets[@]}"; do
  run_one "$target" &
  running=$((running + 1))
  if [ "$running" -ge "$PARALLEL" ]; then wait -n || status=1; running=$((running - 1)); fi
done
while [ "$running" -gt 0 ]; do wait -n || status=1; running=$((running - 1)); done
exit $status
