#!/usr/bin/env bash
# Installs the Debian 12 packages ProstaSim needs (only those missing), then configures and builds
# into build/. Idempotent: with everything present and nothing changed it takes a few seconds.
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(
  cmake g++ make ccache pkg-config
  libcgal-dev libboost-dev libgmp-dev libmpfr-dev
  libgmsh-dev gmsh
  libeigen3-dev
  libsuitesparse-dev libopenblas-dev
  libnifti2-dev libniftiio-dev libznz-dev zlib1g-dev
  libteem-dev libbz2-dev
  libgtest-dev libcli11-dev nlohmann-json3-dev libfmt-dev libssl-dev libtomlplusplus-dev
  calculix-ccx
  python3 python3-numpy python3-nibabel python3-meshio python3-matplotlib python3-gmsh python3-jsonschema
  snakemake
  libjs-three chromium python3-websocket
)
# Only for the fuzz build (scripts/fuzz.sh, which installs them itself): libFuzzer is in clang's
# runtime package. The normal build and CI do not need them.
if [ "${PROSTASIM_FUZZ:-0}" = 1 ]; then PACKAGES+=(clang-14 libclang-rt-14-dev); fi

missing=()
for package in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$package")
  fi
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${#missing[@]} Debian packages: ${missing[*]}"
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# CHOLMOD's supernodal speed rests on BLAS: make sure libblas.so.3 is OpenBLAS, not the reference.
if command -v update-alternatives >/dev/null; then
  blas=$(update-alternatives --query libblas.so.3-x86_64-linux-gnu 2>/dev/null | awk '/^Value:/{print $2}')
  case "$blas" in
    *openblas*|"") ;;
    *) echo "setup: warning: libblas.so.3 points at $blas, not OpenBLAS (CHOLMOD will be slower)";;
  esac
fi

JOBS=${PROSTASIM_JOBS:-$(nproc)}
BUILD_DIR=${PROSTASIM_BUILD_DIR:-build}
if [ ! -f "$BUILD_DIR/CMakeCache.txt" ]; then
  cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release
fi
cmake --build "$BUILD_DIR" -j "$JOBS"
