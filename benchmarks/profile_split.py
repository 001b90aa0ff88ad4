#!/usr/bin/env python3
"""CPU split of a perf profile of the indentation stage: the set-up (samples before the first
step) and each component of a step, from sample counts (all threads: the split back-solve's
second thread too). Why by symbol groups: the stage's own timers are wall clocks, meaningless on a
shared machine; samples count CPU.

    perf record -F 999 -o prof.data build/bin/prostasim-simulate ... --mode dynamic --out-dir OUT
    benchmarks/profile_split.py prof.data 999 [STEPS]      # STEPS default 1000
"""
import collections
import subprocess
import sys

GROUPS = [  # first match wins
    ("correction (A^-1 H^T lambda from columns)", ("slot_force_response", "ImplicitEuler::correct")),
    ("W and Gauss-Seidel", ("term_compliance", "NodeResponseCache::compliance", "TermColumns", "contact::",
                            "slot_entries", "term_nodes", "ConstraintAssembly")),
    ("guide actor loops", ("GuideActor", "guide_signed_distance")),
    ("right-hand side, commit", ("predict_linear", "restrict_to_free", "scatter_free", "ImplicitEuler::commit",
                                 "DynamicTissue::commit")),
    ("back-solve (CHOLMOD + BLAS)", ("cholmod", "openblas", "dtrsv", "dgemv", "CholmodCholesky::solve",
                                     "SubtreeSolve")),
    ("thread hand-over (TaskPair, futex)", ("TaskPair", "futex", "pthread_cond", "__lll_lock")),
    ("output", ("base64", "vtu", "write")),
    ("kernel (page faults, I/O)", ("kernel.kallsyms",)),
    ("libc (malloc, memcpy, memset)", ("libc.so",)),
]
STEP_MARKERS = ("predict_linear", "slot_force_response", "GuideActor::add_constraints")


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    data, hz = sys.argv[1], float(sys.argv[2])
    steps = int(sys.argv[3]) if len(sys.argv) > 3 else 1000
    out = subprocess.run(["perf", "script", "-i", data, "-F", "time,ip,sym,dso"], capture_output=True,
                         text=True, check=True).stdout
    rows = []
    for line in out.splitlines():
        line = line.strip()
        if not line:
            continue
        t, rest = line.split(":", 1)
        parts = rest.split(None, 1)
        rows.append((float(t), parts[1] if len(parts) > 1 else ""))
    first = next((t for t, r in rows if any(m in r for m in STEP_MARKERS)), None)
    if first is None:
        sys.exit(f"{data}: no step samples (symbols {', '.join(STEP_MARKERS)})")

    def group(r):
        return next((name for name, keys in GROUPS if any(k in r for k in keys)), "other")

    setup = sum(1 for t, _ in rows if t < first)
    split = collections.Counter(group(r) for t, r in rows if t >= first)
    print(f"set-up and reading (before the first step): {setup / hz:.2f} s CPU")
    print(f"stepping and writing: {sum(split.values()) / hz:.2f} s CPU; a step ({steps} steps):")
    for name, n in split.most_common():
        print(f"  {name:45s} {1e3 * n / hz / steps:.3f} ms")


if __name__ == "__main__":
    main()
