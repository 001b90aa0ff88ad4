#!/usr/bin/env bash
# Installs what is missing, builds, and runs the whole test suite with ctest.
set -euo pipefail
cd "$(dirname "$0")"
./scripts/setup.sh
BUILD_DIR=${PROSTASIM_BUILD_DIR:-build}
cd "$BUILD_DIR"
ctest --output-on-failure -j "${PROSTASIM_JOBS:-$(nproc)}" "$@"
