# Sourced by the diagnosis stage tests: `diagnose_coarse_work NAME` makes $PROSTASIM_WORK_DIR/NAME
# the working folder with the coarse phantom of the diagnose_coarse_case fixture linked read-only
# (made here when a test is run by hand), and sets BIN, SRC, W, PY, fail(), CASE (the model,
# phantom and markers options), one BLAS thread and PROSTASIM_QUIET; PYTHONPATH holds
# support/measured_rows.py.
set -euo pipefail
BIN="$PROSTASIM_BIN_DIR"
SRC="$PROSTASIM_SOURCE_DIR"
PY=/usr/bin/python3
fail() { echo "FAIL: $*"; exit 1; }
export OPENBLAS_NUM_THREADS=1 PROSTASIM_QUIET=1
export PYTHONPATH="$SRC/tests/stages/support${PYTHONPATH:+:$PYTHONPATH}"

# `refused_diagnose OUT WORDS OPTIONS...`: prostasim-diagnose on the case with OPTIONS must exit 2,
# its message hold WORDS, and nothing be written to OUT.
refused_diagnose() {
  local out=$1 words=$2; shift 2
  set +e
  "$BIN/prostasim-diagnose" "${CASE[@]}" --out-dir "$out" "$@" > "$out.log" 2>&1
  local rc=$?
  set -e
  [ $rc -eq 2 ] || { cat "$out.log"; fail "$*: exit $rc instead of 2"; }
  grep -q -- "$words" "$out.log" || { cat "$out.log"; fail "$*: the message lacks \"$words\""; }
  [ ! -e "$out" ] || fail "$* wrote $out"
}

diagnose_coarse_work() {
  W="$PROSTASIM_WORK_DIR/$1"
  mkdir -p "$W" && cd "$W"
  local coarse="$PROSTASIM_WORK_DIR/diagnose_coarse_case"
  [ -f "$coarse/ready" ] || bash "$SRC/tests/stages/diagnose_coarse_case.sh" > /dev/null || fail "the coarse case"
  rm -rf phantom mesh model && ln -s "$coarse/phantom" phantom && ln -s "$coarse/mesh" mesh && ln -s "$coarse/model" model
  CASE=(--model model/model.json --phantom phantom/phantom.json --markers phantom/markers.csv)
}
