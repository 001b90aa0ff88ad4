#!/usr/bin/env python3
"""Fails when a source includes a header of a library above its own, or a stage main is too long.

The libraries and what each may include (itself and everything below it):
    pipeline <- segmentation <- meshing <- fem <- contact <- scenario <- diagnosis <- stages
    scenario <- planning <- stages  (planning beside diagnosis: neither includes the other)
    pipeline <- needle <- scenario
Files are assigned to a library by folder: pipeline/, segmentation/, meshing/, solver/<library>/,
tests/<library>/ and tests/solver/<library>/ (a library's tests may use what it may). Test
helpers in tests/support/ are followed: a test including one includes what that helper includes.
Stages and benchmarks may include every library.
Namespaces follow the folders: a library's sources and headers open only `prostasim::<library>`
(and namespaces nested in it; the driver in pipeline/driver/ is `prostasim::driver`), or a library
below it for a forward declaration; never the bare `prostasim`.
Usage: check_layers.py SOURCE_DIR [layers|stage-length|namespaces|all]   (default: all)
"""
import os
import re
import sys

BELOW = {
    "pipeline": set(),
    "segmentation": {"pipeline"},
    "meshing": {"segmentation", "pipeline"},
    "fem": {"meshing", "segmentation", "pipeline"},
    "contact": {"fem", "meshing", "segmentation", "pipeline"},
    "needle": {"pipeline"},
    "scenario": {"contact", "needle", "fem", "meshing", "segmentation", "pipeline"},
}
BELOW["diagnosis"] = BELOW["scenario"] | {"scenario"}
BELOW["planning"] = BELOW["scenario"] | {"scenario"}
EVERYTHING = set(BELOW) | {"diagnosis", "planning"}
STAGE_MAIN_MAX_LINES = 120
# Stage mains allowed past the limit while their logic moves into a library, each with its length
# then (it must not grow); empty: every stage main is within the limit.
LONG_STAGE_MAINS = {}
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)
NAMESPACE = re.compile(r'^\s*namespace\s+(prostasim(?:::\w+)*)\s*\{', re.M)


def library_of(relative_path):
    parts = relative_path.split("/")
    if parts[0] in ("pipeline", "segmentation", "meshing"):
        return parts[0]
    if parts[0] == "solver" and len(parts) > 2:
        return parts[1]
    if parts[0] == "tests" and len(parts) > 2:
        if parts[1] == "solver" and len(parts) > 3:
            return parts[2]
        if parts[1] in BELOW:
            return parts[1]
    return None  # stages, benchmarks, tests/support (followed from the tests that use them)


def included_libraries(path, support_dir, seen=None):
    """(library, header) for every prostasim header path includes, through tests/support."""
    seen = set() if seen is None else seen
    with open(path, encoding="utf-8") as f:
        text = f.read()
    found = []
    for header in INCLUDE.findall(text):
        match = re.match(r"prostasim/([a-z_]+)/", header)
        if match:
            found.append((match.group(1), header))
            continue
        helper = os.path.join(support_dir, header)
        if os.path.isfile(helper) and helper not in seen:
            seen.add(helper)
            found += [(lib, f"{header} -> {h}") for lib, h in included_libraries(helper, support_dir, seen)]
    return found


def namespace_problems(relative, own, allowed, text):
    """Namespaces a library file opens that are not its own (or a lower library's, to forward-declare)."""
    own_namespace = "driver" if relative.startswith("pipeline/driver/") else own
    problems = []
    for name in NAMESPACE.findall(text):
        parts = name.split("::")
        if len(parts) == 1:
            problems.append(f"{relative}: opens namespace prostasim; use prostasim::{own_namespace}")
        elif parts[1] != own_namespace and parts[1] not in allowed - {own}:
            problems.append(f"{relative}: opens namespace {name}; a file of '{own}' uses "
                            f"prostasim::{own_namespace}")
    return problems


def main():
    root = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else ".")
    what = sys.argv[2] if len(sys.argv) > 2 else "all"
    if what not in ("layers", "stage-length", "namespaces", "all"):
        print(f"unknown check '{what}': use layers, stage-length, namespaces or all")
        return 2
    support_dir = os.path.join(root, "tests", "support")
    problems = []
    checked = 0
    for top in ("pipeline", "segmentation", "meshing", "solver", "stages", "tests", "benchmarks"):
        for folder, _, names in os.walk(os.path.join(root, top)):
            for name in sorted(names):
                if not name.endswith((".cpp", ".hpp", ".h")):
                    continue
                path = os.path.join(folder, name)
                relative = os.path.relpath(path, root)
                own = library_of(relative)
                allowed = EVERYTHING if own is None else BELOW[own] | {own}
                checked += 1
                if what in ("namespaces", "all") and own is not None and top != "tests":
                    with open(path, encoding="utf-8") as f:
                        problems += namespace_problems(relative, own, allowed, f.read())
                for library, header in (included_libraries(path, support_dir) if what in ("layers", "all") else []):
                    if library not in EVERYTHING:
                        problems.append(f"{relative}: includes {header}: unknown library '{library}'")
                    elif library not in allowed:
                        problems.append(f"{relative}: includes {header}: library '{library}' is above "
                                        f"'{own}' (it may include: {', '.join(sorted(allowed))})")
                if what in ("stage-length", "all") and top == "stages" and name.endswith(".cpp"):
                    with open(path, encoding="utf-8") as f:
                        lines = sum(1 for _ in f)
                    if lines > LONG_STAGE_MAINS.get(name, STAGE_MAIN_MAX_LINES):
                        problems.append(f"{relative}: {lines} lines; a stage main stays within "
                                        f"{LONG_STAGE_MAINS.get(name, STAGE_MAIN_MAX_LINES)} (move the logic "
                                        f"into a library)")
    for problem in problems:
        print(problem)
    print(f"checked {checked} files: {len(problems)} problem(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
