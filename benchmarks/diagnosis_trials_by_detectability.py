#!/usr/bin/env python3
"""Sort truth trials by whether the data could show their hidden effect at all.

Usage: diagnosis_trials_by_detectability.py CASE TAG
  CASE: the case directory benchmarks/diagnosis_truth_trials.sh ran in; TAG: its TAG (the trial
  directories are CASE/truth_trials/*_TAG).

Each null trial's diagnosis.json holds the detection limits of every candidate against its error
model (noise + model floor): the smallest change the deciding test sees half of the time and 90 %
of the time. Their median over the nulls places each drawn effect: beyond the 90 % limit, between
the two, or inside the 50 % one (an effect the data cannot show; the diagnosis should name nothing
rather than a stand-in). Prints one row per trial, the named-first rate per class and the nulls'
median limits of every candidate parameter on each side (also the sides no trial drew).
"""
import glob
import json
import os
import statistics
import sys

case, tag = sys.argv[1], sys.argv[2]
trials = sorted(glob.glob(os.path.join(case, "truth_trials", f"*_{tag}")))
rows, limits_by_null = [], []
for d in trials:
    try:
        truth = json.load(open(os.path.join(d, "measured", "truth.json")))
        report = json.load(open(os.path.join(d, "diagnosis", "diagnosis.json")))
    except FileNotFoundError:
        continue
    hidden = dict(truth["effects"])
    name = os.path.basename(d)[: -len(tag) - 1]
    rows.append((name, hidden, report))
    if not hidden:
        limits_by_null.append(report["diagnosis"].get("detection_limits", {}))
if not limits_by_null:
    sys.exit(f"{case}: no null trial with tag {tag} (its detection limits place the others)")


def limit(effect, parameter, power, side):
    values = []
    for limits in limits_by_null:
        for d in limits.get(effect, []):
            if d["parameter"] == parameter and d["power"] == power and d[side] is not None:
                values.append(d[side])
    return statistics.median(values) if values else None


def place(effect, parameters, candidates):
    """'90', '50' or 'below': where the hidden effect lies, by the best placed of its parameters that
    move from their null and that the data see alone (a relaxation time is seen only through its
    relaxed fraction)."""
    spec = [c for c in candidates if c["effect"] == effect][0]
    rank = {"90": 2, "50": 1, "below": 0}
    best, text = None, "no parameter seen alone"
    for p, v in zip(spec["parameters"], parameters.values()):
        if v == p["null"]:
            continue
        side = "upper_value" if v > p["null"] else "lower_value"
        l90, l50 = limit(effect, p["name"], 0.9, side), limit(effect, p["name"], 0.5, side)
        if l90 is None and l50 is None:
            other = "lower_value" if side == "upper_value" else "upper_value"
            if limit(effect, p["name"], 0.5, other) is not None and best is None:
                best, text = "below", f"{p['name']} {v:g}; not seen this way within the documented range"
            continue
        beyond = (lambda x: x is not None and v >= x) if v > p["null"] else (lambda x: x is not None and v <= x)
        cls = "90" if beyond(l90) else "50" if beyond(l50) else "below"
        shown = lambda x: "-" if x is None else f"{x:.3g}"
        if best is None or rank[cls] > rank[best]:
            best, text = cls, f"{p['name']} {v:g}; limits 50 % {shown(l50)}, 90 % {shown(l90)}"
    return best or "below", text


classes = {"90": [0, 0], "50": [0, 0], "below": [0, 0], "null": [0, 0]}
print("| trial | hidden | named first | class | where it lies |")
print("|---|---|---|---|---|")
for name, hidden, report in rows:
    added = report["diagnosis"]["added_effects"]
    first = added[0] if added else "nothing"
    if not hidden:
        cls, text, right = "null", "-", not added
    else:
        (effect, parameters), = hidden.items()
        cls, text = place(effect, parameters, report["candidates"])
        right = first == effect
    classes[cls][0] += right
    classes[cls][1] += 1
    shown = "; ".join(f"{k} {','.join(f'{x:g}' for x in v.values())}" for k, v in hidden.items()) or "none"
    print(f"| {name} | {shown} | {first} | {cls} | {text} |")
print()
labels = {"90": "beyond the 90 % limit", "50": "between the 50 % and 90 % limits",
          "below": "inside the 50 % limit", "null": "nulls (right = nothing named)"}
for cls, (right, total) in classes.items():
    if total:
        print(f"{labels[cls]}: {right}/{total} named first and right")
print()
print("the nulls' median limits (50 % / 90 %):")
sides = sorted({(e, d["parameter"], side) for limits in limits_by_null for e, v in limits.items() for d in v
                for side in ("lower_value", "upper_value") if d[side] is not None})
for effect, parameter, side in sides:
    l50, l90 = limit(effect, parameter, 0.5, side), limit(effect, parameter, 0.9, side)
    shown = lambda x: "-" if x is None else f"{x:.3g}"
    print(f"  {effect} {parameter} {'below' if side == 'lower_value' else 'above'}: {shown(l50)} / {shown(l90)}")
