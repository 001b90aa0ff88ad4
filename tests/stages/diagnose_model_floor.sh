#!/bin/bash
# ctest-cost: 90
# ctest-fixture: diagnose_coarse_case
# prostasim-diagnose --model-floor refined on the coarse phantom (short push and hold):
# 1. the floor's difference (model_floor.csv: the refined mesh's null prediction minus the
#    model's, sampled as measured) equals the one computed independently from the twin's
#    noise-free data files: `--truth fine-mesh` on a refined mesh of the same seed minus
#    `--truth same`, row by row to the files' decimals; with it the diagnosis names nothing on
#    those fine-mesh data and says the residual is at noise + model floor;
# 2. a null fine-mesh trial (the twin's default fine mesh, another seed than the floor's four,
#    with noise): with the floor nothing is named, without it (`--model-floor none`, one round)
#    a stand-in effect is named to explain pure mesh error; with the modal form
#    (`--model-floor-form modal`, the same four refined predictions) nothing is named either, the
#    remainder per row is below the diagonal floor's sigma, the difference is the same, and the
#    chi-square of every judged row (the data and the modes' rows) is what diagnosis.json reports;
# 3. a second run reuses the kept meshes and predictions and writes the same model_floor.csv;
#    a bad --model-floor exits 2 naming the option and writes nothing.
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/diagnose_coarse_work.sh"
diagnose_coarse_work diagnose_model_floor
rm -rf same fine101 fine d_* floor1 floor4 mesh101 fine_mesh bad* elsewhere
SHORT=(--travel-mm 3 --hold-s 1 --forward-time-step 0.5)

twin() {  # out folder, then options
  local out=$1; shift
  "$BIN/prostasim-twin" "${CASE[@]}" "${SHORT[@]}" --out-dir "$out" "$@" > "$out.log" 2>&1 || { cat "$out.log"; fail "twin $out"; }
}
diagnose() {  # data folder, out folder, then options
  local data=$1 out=$2; shift 2
  "$BIN/prostasim-diagnose" "${CASE[@]}" "${SHORT[@]}" --measured-markers "$data/markers.csv" \
    --measured-force "$data/force.csv" --out-dir "$out" --no-figures --threads 1 "$@" > "$out.log" 2>&1 \
    || { tail -30 "$out.log"; fail "diagnose $out"; }
}

# 1. The floor against the twin's own refined-minus-default difference.
twin same --noise-free --seed 5
twin fine101 --noise-free --seed 5 --truth fine-mesh --truth-mesh-seed 101 --truth-mesh-dir mesh101
diagnose fine101 d_exact --model-floor refined --model-floor-meshes 1 --model-floor-seed 101 --model-floor-dir floor1
$PY - <<'PY' || fail "the floor is not the refined-minus-default difference"
import csv, json
from measured_rows import rows
same, fine = rows("same"), rows("fine101")
floor = list(csv.DictReader(open("d_exact/model_floor.csv")))
assert len(floor) == len(same) == len(fine), (len(floor), len(same), len(fine))
worst = {"mm": 0.0, "mN": 0.0}
for f, m, r in zip(floor, same, fine):
    u = f["unit"]
    worst[u] = max(worst[u], abs(float(f["difference"]) - (r - m)))
    assert abs(float(f["model_null"]) - m) <= (1e-5 if u == "mm" else 1e-3), (f, m)
print("largest |floor - (fine - same)|:", worst)
assert worst["mm"] <= 2e-5 and worst["mN"] <= 2e-3, worst  # the files' 5 and 3 decimals
force_d = max(abs(r - m) for f, m, r in zip(floor, same, fine) if f["unit"] == "mN")
assert force_d > 100.0, force_d  # a real mesh error (the coarse mesh is stiffer), not nothing
j = json.load(open("d_exact/diagnosis.json"))
assert j["diagnosis"]["added_effects"] == [], j["diagnosis"]["added_effects"]
u = j["model_floor"]["unexplained_residual"]
assert not u["unexplained"] and "noise + model floor" in u["statement"], u
assert j["model_floor"]["mode"] == "refined" and j["model_floor"]["meshes"][0]["seed"] == 101, j["model_floor"]
PY

# 2. A null fine-mesh trial with noise: nothing with the floor, a stand-in without it.
twin fine --seed 43 --truth fine-mesh --truth-mesh-dir fine_mesh
diagnose fine d_floor --model-floor refined --model-floor-dir floor4
diagnose fine d_none --model-floor none --max-rounds 1
$PY - <<'PY' || fail "null fine-mesh trial"
import json
with_floor = json.load(open("d_floor/diagnosis.json"))
without = json.load(open("d_none/diagnosis.json"))
t = json.load(open("fine/truth.json"))
assert t["effects"] == {} and t["truth"]["kind"] == "fine-mesh", t["effects"]
seeds = [m["seed"] for m in with_floor["model_floor"]["meshes"]]
assert len(seeds) == 4 and t["truth"]["mesh_seed"] not in seeds, (seeds, t["truth"]["mesh_seed"])
print("with the floor:", with_floor["diagnosis"]["added_effects"], with_floor["model_floor"]["unexplained_residual"]["statement"])
print("without:", without["diagnosis"]["added_effects"])
assert with_floor["diagnosis"]["added_effects"] == [], with_floor["diagnosis"]["added_effects"]
assert len(without["diagnosis"]["added_effects"]) == 1, without["diagnosis"]["added_effects"]
assert without["model_floor"]["mode"] == "none"
PY
diagnose fine d_modal --model-floor refined --model-floor-dir floor4 --model-floor-form modal
$PY - <<'PY' || fail "null fine-mesh trial, modal floor"
import csv, json
modal, diagonal = json.load(open("d_modal/diagnosis.json")), json.load(open("d_floor/diagnosis.json"))
m = modal["model_floor"]
print("modal:", modal["diagnosis"]["added_effects"], [x["mode"] for x in m["modes"]],
      {c: v["remainder_sigma_over_noise"] for c, v in m["channels"].items()}, m["unexplained_residual"]["statement"])
assert m["form"] == "modal" and "form" not in diagonal["model_floor"], m.get("form")
assert modal["diagnosis"]["added_effects"] == [], modal["diagnosis"]["added_effects"]
names = [x["mode"] for x in m["modes"]]
assert names[:4] == [f"mesh_draw_{k}" for k in range(1, 5)] and "force_scale" in names and "difference" in names, names
# The modes carry what the diagonal form spread over every row: their size is the diagonal
# floor's, and the per-row remainder left beside them is well below the diagonal sigma (coarse
# case, 3 mm, curved contact points: force modes 11.9 sigma RMS and remainder 4.5 against 11.0,
# markers remainder 0.55 against 0.98; on facets, whose mesh scatter is larger, the remainder was
# 5.0 against 43 and 0.94 against 1.42).
remainder = {c: m["channels"][c]["remainder_sigma_over_noise"] for c in ("force", "markers")}
carried = {c: m["channels"][c]["modes_sd_rms_over_noise"] for c in ("force", "markers")}
spread = {c: diagonal["model_floor"]["channels"][c]["floor_sigma_rms_over_noise"] for c in ("force", "markers")}
assert remainder["force"] < 0.5 * spread["force"] < carried["force"], (remainder, spread, carried)
assert remainder["markers"] < spread["markers"], (remainder, spread)
assert len(m["leave_one_out"]) == 4 and m["modes_leverage"]["total"] <= len(names) + 1e-9, m["modes_leverage"]
u = m["unexplained_residual"]
assert not u["unexplained"] and "model_floor_modes" in u["channels"] and len(u["mode_amplitudes_prior_sd"]) == len(names), u
rounds = modal["diagnosis"]["rounds"]
assert abs(rounds[0]["chi_square"] - u["chi_square"]) <= 1e-6 * u["chi_square"], (rounds[0]["chi_square"], u["chi_square"])
a, b = list(csv.DictReader(open("d_modal/model_floor.csv"))), list(csv.DictReader(open("d_floor/model_floor.csv")))
assert [r["difference"] for r in a] == [r["difference"] for r in b] and "mode_force_scale" in a[0], a[0].keys()
PY

# 3. The kept floor is reused, also when the instruments' file lies elsewhere (no paths in its key); bad options.
mkdir -p elsewhere && cp "$PROSTASIM_SOURCE_DIR/data/instruments.json" elsewhere/
diagnose fine d_again --model-floor refined --model-floor-dir floor4 --noise elsewhere/instruments.json
grep -q "made earlier" d_again.log || { cat d_again.log; fail "the second run built the floor again"; }
"$PY" -c 'import json,sys; f=json.load(open(sys.argv[1]))["model_floor"]; sys.exit(f["cached_predictions"] != f["refined_meshes"])' \
  d_again/diagnosis.json || fail "the second run did not read its refined predictions back"
cmp -s d_floor/model_floor.csv d_again/model_floor.csv || fail "the kept floor gave another model_floor.csv"
MEASURED=("${SHORT[@]}" --measured-markers fine/markers.csv --measured-force fine/force.csv)
refused_diagnose bad1 "--model-floor" "${MEASURED[@]}" --model-floor finer
refused_diagnose bad2 "--model-floor-meshes >= 3" "${MEASURED[@]}" --model-floor refined --model-floor-form modal \
  --model-floor-meshes 2
refused_diagnose bad3 "--model-floor-along-candidates needs --model-floor-form modal" "${MEASURED[@]}" --model-floor refined \
  --model-floor-along-candidates
refused_diagnose bad4 '--model-floor-along-size "median": give mean or largest' "${MEASURED[@]}" --model-floor refined \
  --model-floor-form modal --model-floor-along-candidates --model-floor-along-size median
refused_diagnose bad5 '--model-floor-cell-size-mm -2 must be >= 0' "${MEASURED[@]}" --model-floor refined --model-floor-cell-size-mm -2
echo "PASS"
