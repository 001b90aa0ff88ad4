#!/bin/bash
# ctest-cost: 50
# The report in a real browser. `prostasim report` on a small case of real stage outputs
# (tests/data/report_case.tar.xz: every stage of the default pipeline on a coarse phantom, made by
# scripts/report/make_test_case.sh), then headless Debian Chromium opens report.html from disk
# and scripts/report/check_in_browser.py checks: (a) no JavaScript error, (b) every number of the
# page tied to a JSON file equals it (at least 30 in the summary), (c) the 3D canvas rendered and
# is not blank, (d) every link resolves, (e) nothing fetched over http(s), (f) no sideways scroll
# at 1280 px and the summary within the first 800 px. Writing the report twice gives the same
# bytes. Then a tampered copy (a JSON value changed after the page was written, a linked log
# removed, the 3D data removed, a console error, an http image, a too-wide block) must fail each
# check: the checker can fail.
set -euo pipefail
BIN="$PROSTASIM_BIN_DIR"
SRC="$PROSTASIM_SOURCE_DIR"
W="$PROSTASIM_WORK_DIR/report_browser"
PY=/usr/bin/python3
CHECK="$SRC/scripts/report/check_in_browser.py"
fail() { echo "FAIL: $*"; exit 1; }
if [ ! -x /usr/bin/chromium ]; then fail "/usr/bin/chromium missing: run scripts/setup.sh (Debian package chromium)"; fi
rm -rf "$W" && mkdir -p "$W" && cd "$W"
# Python's tarfile (lzma built in), so no xz-utils is needed.
$PY -c "import sys, tarfile; tarfile.open(sys.argv[1]).extractall(sys.argv[2])" "$SRC/tests/data/report_case.tar.xz" .
case_dir=$W/report_case

# 1. The page and its assets; a second run writes the same bytes.
"$BIN/prostasim" report -C "$case_dir" > report.log 2>&1 || { cat report.log; fail "prostasim report"; }
digest() { (cd "$case_dir" && sha256sum report.html report_files/*); }
digest > first.sha256
"$BIN/prostasim" report -C "$case_dir" > report2.log 2>&1 || { cat report2.log; fail "second prostasim report"; }
digest | diff first.sha256 - || fail "the report is not deterministic"
for f in three.min.js OrbitControls.js scene.js view3d.js; do
  [ -s "$case_dir/report_files/$f" ] || fail "report_files/$f missing"
done
# Both experiments and both diagnoses are in the summary.
for words in ">indentation</a>" ">insertion</a>" "<b>boundary_penalty</b>" "<b>bevel_curvature</b>"; do
  grep -q "$words" "$case_dir/report.html" || fail "the summary lacks $words"
done

# 2. In the browser.
$PY "$CHECK" "$case_dir/report.html" --min-numbers 30 --canvas-screenshot canvas.png | tee check.log ||
  fail "the report fails in the browser (check.log)"

# 3. A tampered copy: every check must notice.
cp -a "$case_dir" tampered
$PY - tampered <<'EOF'
import json, pathlib, sys
case = pathlib.Path(sys.argv[1])
comparison = case / "comparison/indentation/comparison.json"
data = json.loads(comparison.read_text())
data["rmse_mm"] += 0.05                      # (b) the page no longer matches its source
comparison.write_text(json.dumps(data))
lock = json.loads((case / "prostasim.lock.json").read_text())
(case / lock["stages"]["mesh"]["log"]).unlink()  # (d) a log the page links is gone
(case / "report_files/scene.js").unlink()      # (c) no 3D data: no canvas
page = case / "report.html"
html = page.read_text().replace(
    "</body>", '<img src="http://127.0.0.1:9/x.png">'                # (e) a network fetch
    '<div style="width:3000px">wide</div>'                            # (f) sideways scroll
    "<script>console.error('tampered')</script></body>")              # (a) a console error
page.write_text(html)
EOF
if $PY "$CHECK" tampered/report.html --min-numbers 30 > tampered.log 2>&1; then
  cat tampered.log; fail "the checker passed a tampered report"
fi
for what in "(a) console error: tampered" "(b) comparison/indentation/comparison.json#/rmse_mm" \
            "(c) no 3D canvas" "(d) link logs/mesh-" "(e) the page fetched http://127.0.0.1:9/x.png" \
            "(f) the page is"; do
  grep -qF "$what" tampered.log || { cat tampered.log; fail "the checker missed: $what"; }
done
echo "report_browser: OK ($(grep -c . check.log) checks held; the tampered copy failed all six)"
