#!/bin/bash
# ctest-cost: 36
# ctest-fixture: diagnose_coarse_case
# prostasim-twin --truth calculix on the coarse phantom (3 mm push, 1 s hold, noise-free, one
# first increment per ccx step, so it stays small): truth.json says what made the data (kind, law,
# ccx version as `ccx -v` prints it, increments, driven nodes); the linear law reproduces the
# diagnosis' own model (the same mesh, loads and law: a control of the driving and of the
# reaction-force sum); the NLGEOM neo-Hookean law gives the force gap over the linear model that
# the law predicts: positive and of the size of the project's own neo-Hookean model
# (hyperelastic_material = 1, contact-driven) at the end of the push, markers moved by less than
# the noise; a hidden boundary penalty (springs) is reproduced by the linear law too. Refusals: ccx missing, ccx not converging (a stand-in ccx that fails), hidden
# hyperelastic_material, --insertion, a bad --truth-law. A second run writes the same bytes (ccx on
# one thread), and so does one that reuses ccx's run from --truth-ccx-cache (the same deck and
# ccx; a changed deck or another ccx runs again). Skipped (77) without ccx.
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/diagnose_coarse_work.sh"
command -v ccx > /dev/null || { echo "SKIP: ccx (CalculiX) is not installed"; exit 77; }
diagnose_coarse_work twin_truth_calculix
rm -rf own own_nh lin lin_again lin_reused lin_relax own_relax ccx_cache nh own_bp lin_bp bad* fake_ccx no_ccx
SHORT=(--travel-mm 3 --hold-s 1 --noise-free --seed 2)

run() {  # out folder, then options
  local out=$1; shift
  "$BIN/prostasim-twin" "${CASE[@]}" "${SHORT[@]}" --out-dir "$out" "$@" > "$out.log" 2>&1 || { cat "$out.log"; fail "twin $out"; }
}
run own
run own_nh --effects hyperelastic_material=1
run lin --truth calculix --truth-law linear
run nh --truth calculix --truth-increments 1
# The ccx cache: the first run with it (lin_again) runs ccx and keeps the run, the second reuses it
# and writes the bytes ccx's own run gives; a hidden relaxation (applied to the force after ccx)
# reuses it too; a changed deck (a hidden boundary penalty, lin_bp) and another ccx (the failing
# stand-in below) do not.
run lin_again --truth calculix --truth-law linear --truth-ccx-cache ccx_cache
for f in markers.csv force.csv truth.json; do cmp -s "lin/$f" "lin_again/$f" || fail "a second calculix run wrote another $f"; done
run lin_reused --truth calculix --truth-law linear --truth-ccx-cache ccx_cache
for f in markers.csv force.csv; do cmp -s "lin/$f" "lin_reused/$f" || fail "a reused ccx run wrote another $f"; done
grep -q "reused from ccx_cache" lin_reused.log || { cat lin_reused.log; fail "the second cached run ran ccx"; }
run lin_relax --truth calculix --truth-law linear --truth-ccx-cache ccx_cache --effects viscoelastic_relaxation=3,0.25
run own_relax --effects viscoelastic_relaxation=3,0.25
run own_bp --effects boundary_penalty=1
run lin_bp --truth calculix --truth-law linear --effects boundary_penalty=1 --truth-ccx-cache ccx_cache

CCX_VERSION=$( (ccx -v 2>&1 || true) | sed -n 's/.*Version \([^ ]*\).*/\1/p' | head -1)
CCX_VERSION="$CCX_VERSION" $PY - <<'PY' || fail "calculix truth"
import csv, json, os
import numpy as np
lumen = len(json.load(open("mesh/node_sets.json"))["sets"]["rectal_lumen"])
for d, law in (("lin", "linear"), ("nh", "neo_hookean")):
    t = json.load(open(f"{d}/truth.json"))["truth"]
    assert t["kind"] == "calculix" and t["law"] == law, t
    assert t["ccx_version"] == os.environ["CCX_VERSION"], (t["ccx_version"], os.environ["CCX_VERSION"])
    assert t["nlgeom"] == (law == "neo_hookean"), t
    assert t["driven_nodes"] > 0 and t["driven_nodes"] <= lumen, t
    assert t["increments"] >= t["steps"] > 0 and t["increments_per_step"] >= 1, t
    assert "model_error_signal" in t, t
    assert t["contact_surface_shape"] == "curved", t  # the default's points chose the driven nodes

def force(d):
    return {float(r["time_s"]): float(r["contact_force_mN"]) for r in csv.DictReader(open(f"{d}/force.csv"))}
def markers(d):
    return {(float(r["time_s"]), r["marker"]): np.array([float(r[k]) for k in ("dx_mm", "dy_mm", "dz_mm")])
            for r in csv.DictReader(open(f"{d}/markers.csv"))}
own, own_nh, lin, nh = force("own"), force("own_nh"), force("lin"), force("nh")
assert own.keys() == lin.keys() == nh.keys(), "the samples differ"
# The linear law is the model: the force to the file's 3 decimals and ccx's 7 digits (measured
# 0.004 mN), the markers to the file's 5 decimals (measured: one unit of the last, 1e-5 mm).
# So does it with a hidden boundary penalty (the springs as ccx SPRING1 elements; measured 0.005 mN).
mo, ml, mn = markers("own"), markers("lin"), markers("nh")
for a, b in (("own", "lin"), ("own_bp", "lin_bp")):
    fa, fb, ma, mb = force(a), force(b), markers(a), markers(b)
    worst_force = max(abs(fb[t] - fa[t]) for t in fa)
    worst_marker = max(np.abs(mb[k] - ma[k]).max() for k in ma)
    print(f"linear ccx vs model ({b}): force {worst_force:.4f} mN, markers {worst_marker:.2e} mm at most")
    assert worst_force <= 0.05 and worst_marker <= 2.01e-5, (b, worst_force, worst_marker)
# The ccx cache: reuse says so in truth.json, which is otherwise the uncached run's.
truth = {d: json.load(open(f"{d}/truth.json"))["truth"] for d in ("lin", "lin_again", "lin_reused", "lin_relax", "lin_bp")}
assert [truth[d]["ccx_reused"] for d in truth] == [False, False, True, True, False], {d: t["ccx_reused"] for d, t in truth.items()}
assert truth["lin"]["deck_sha256"] == truth["lin_reused"]["deck_sha256"] == truth["lin_relax"]["deck_sha256"]
assert truth["lin_bp"]["deck_sha256"] != truth["lin"]["deck_sha256"]
assert {k: v for k, v in truth["lin_reused"].items() if k != "ccx_reused"} == {k: v for k, v in truth["lin"].items() if k != "ccx_reused"}
relaxed, own_relaxed = force("lin_relax"), force("own_relax")
worst = max(abs(relaxed[t] - own_relaxed[t]) for t in relaxed)
print(f"reused ccx run with a hidden relaxation vs the model's: force {worst:.4f} mN at most")
# The relaxation of the reused force at the instrument samples against the model's at its own
# steps (measured 2.3 mN): within a quarter of the load cell's 20 mN, and far from the unrelaxed.
assert worst <= 5.0 and relaxed[6.0] < lin[6.0] - 100, (worst, relaxed[6.0], lin[6.0])
bp = json.load(open("lin_bp/truth.json"))["truth"]
assert bp["spring_nodes"] > 0 and json.load(open("lin/truth.json"))["truth"]["spring_nodes"] == 0, bp
assert force("own_bp")[6.0] - own[6.0] > 100, "the penalty changed nothing"
# The law's force gap at the end of the push (3 mm at 0.5 mm/s: 6 s): CalculiX NLGEOM neo-Hookean
# against the project's neo-Hookean model, both over the linear one: the same sign, far above the
# load cell's 20 mN, and the driven truth's gap the smaller (measured 466.0 against 579.5 mN on
# the default curved contact points; 576.4 against 777.8 on facets): its contact nodes are pinned
# to the linear run's path and cannot slide along the guide as the project's frictionless contact
# lets them (its step repeats the contact round about the equilibrium). The contact-loaded truth,
# which agrees with the project's neo-Hookean model, is stage.twin_truth_calculix_contact's and
# docs/benchmarks/diagnosis.md's.
end = 6.0
gap_ccx, gap_own = nh[end] - own[end], own_nh[end] - own[end]
print(f"force gap at {end} s: CalculiX {gap_ccx:.1f} mN, own neo-Hookean {gap_own:.1f} mN, linear {own[end]:.1f} mN")
assert gap_ccx > 10 * 20.0 and gap_own > 0, (gap_ccx, gap_own)
assert 0.6 < gap_ccx / gap_own < 1.0, (gap_ccx, gap_own)
# The gap grows with the travel during the push, faster than the travel (the law's stiffening):
# from one sample to the next it never falls by more than the load cell's sigma, and at the end
# it is more than twice the gap at half the push (measured 3.9 times, 3.7 on facets). Not
# strictly at every sample: the driven set grows by whole nodes at the samples (12 nodes here;
# two join at 3.5 s and the gap dips by 2.7 mN there), each pinned to the linear run's path.
push = [t for t in sorted(own) if 0 < t <= end]
gaps = [nh[t] - own[t] for t in push]
print("gap along the push:", [round(g, 1) for g in gaps])
assert all(b > a - 20.0 for a, b in zip(gaps, gaps[1:])), gaps
assert gaps[-1] > 2 * (nh[end / 2] - own[end / 2]) > 0, gaps
# The markers move, by less than the camera noise (0.08 mm) at 3 mm: the law changes the force most.
dm = max(np.linalg.norm(mn[k] - mo[k]) for k in mo)
print(f"markers: neo-Hookean ccx vs linear model at most {dm:.4f} mm")
assert 1e-4 < dm < 0.08, dm
PY

expect_code() {  # expected code, words the message must contain, out folder, then options
  local want=$1 words=$2 out=$3; shift 3
  set +e; env PATH="${TWIN_PATH:-$PATH}" "$BIN/prostasim-twin" "${CASE[@]}" "${SHORT[@]}" --out-dir "$out" "$@" > "$out.log" 2>&1; local rc=$?; set -e
  [ $rc -eq "$want" ] || { cat "$out.log"; fail "exit $rc instead of $want: $*"; }
  grep -q -- "$words" "$out.log" || { cat "$out.log"; fail "message lacks \"$words\": $*"; }
  [ ! -e "$out" ] || fail "the twin wrote $out on bad input"
}
expect_code 2 "give neo_hookean or linear" bad_law --truth calculix --truth-law mooney
expect_code 2 "indentation only" bad_insertion --truth calculix --insertion
expect_code 3 "leave hyperelastic_material out" bad_hidden --truth calculix --effects hyperelastic_material=1
# No ccx on the PATH (the twin's own libraries are linked by rpath, no PATH needed).
mkdir -p no_ccx
TWIN_PATH="$PWD/no_ccx" expect_code 3 "ccx on the PATH" bad_missing --truth calculix
# A ccx that reports its version but does not converge: exit 3 naming the settings and the log.
mkdir -p fake_ccx
printf '#!/bin/sh\nif [ "$1" = -v ]; then echo "This is Version 2.20"; exit 0; fi\necho " *ERROR: too many cutbacks"; exit 201\n' > fake_ccx/ccx
chmod +x fake_ccx/ccx
TWIN_PATH="$PWD/fake_ccx:$PATH" expect_code 3 "truth-increments" bad_diverge --truth calculix
# Another ccx (its bytes) does not reuse the real one's run of the same deck.
TWIN_PATH="$PWD/fake_ccx:$PATH" expect_code 3 "did not converge" bad_cached --truth calculix --truth-law linear \
  --truth-ccx-cache ccx_cache
rm -rf "$(sed -n 's/.* see \(.*\)\/truth\.ccx\.log.*/\1/p' bad_cached.log | head -1)"
grep -q "did not converge" bad_diverge.log || { cat bad_diverge.log; fail "no 'did not converge'"; }
# Increments and steps said apart (the stand-in converged none).
grep -q "0 increments converged, the last in step 0 of [1-9]" bad_diverge.log || { cat bad_diverge.log; fail "increments and steps"; }
# The failed run's ccx folder is kept for inspection and named; this test removes it.
kept=$(sed -n 's/.* see \(.*\)\/truth\.ccx\.log.*/\1/p' bad_diverge.log | head -1)
[ -n "$kept" ] && [ -f "$kept/truth.inp" ] || { cat bad_diverge.log; fail "the failed ccx folder is not named"; }
rm -rf "$kept"
echo "PASS"
