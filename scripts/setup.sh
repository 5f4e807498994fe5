#!/usr/bin/env bash
# Installs grainmesh's build and test dependencies from Debian 12 packages.
# Idempotent: packages already present are skipped, so a second run is quick.
# --bench also installs what the benchmark suite's plots and peers need.
set -euo pipefail

packages=(
  build-essential cmake pkg-config git
  libopenvdb-dev libboost-iostreams-dev libtbb-dev libblosc-dev
  libhdf5-dev hdf5-tools
  libdraco-dev draco
  libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev libtomlplusplus-dev libspdlog-dev libfmt-dev
  libtiff-dev libpng-dev nlohmann-json3-dev liblmdb-dev
  libopenmpi-dev openmpi-bin
)
if [ "${1:-}" = "--bench" ]; then
  packages+=(python3 python3-matplotlib python3-h5py python3-vtk9 libmeshoptimizer-dev gzip)
fi

missing=()
for pkg in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$pkg")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages present"
  exit 0
fi

if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO=sudo; else
    echo "setup: missing packages (${missing[*]}); run as root to install them" >&2
    exit 1
  fi
else
  SUDO=
fi

echo "setup: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
