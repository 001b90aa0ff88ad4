# Sourced by the stage tests that run on the shared phantom case (tests/stages/phantom_case.sh):
# `phantom_case_work NAME [copy]` makes $PROSTASIM_WORK_DIR/NAME the (fresh) working folder, with
# the case's phantom, segment and mesh linked read-only and its model linked, or copied with `copy`
# (for tests that write beside it). Sets BIN, SRC, W, PY, fail() and PROSTASIM_QUIET.
set -euo pipefail
BIN="$PROSTASIM_BIN_DIR"
SRC="$PROSTASIM_SOURCE_DIR"
PY=/usr/bin/python3
fail() { echo "FAIL: $*"; exit 1; }
export PROSTASIM_QUIET=1

phantom_case_work() {
  W="$PROSTASIM_WORK_DIR/$1"
  rm -rf "$W" && mkdir -p "$W" && cd "$W"
  local case_dir="$PROSTASIM_WORK_DIR/phantom_case"
  [ -f "$case_dir/ready" ] || fail "the phantom_case fixture is missing (run through ctest: stage.phantom_case)"
  ln -s "$case_dir/phantom" phantom && ln -s "$case_dir/segment" segment && ln -s "$case_dir/mesh" mesh
  if [ "${2:-}" = copy ]; then cp -r "$case_dir/model" model; else ln -s "$case_dir/model" model; fi
}
