#!/usr/bin/env bash
# Installs every build and test dependency of grcpose from Debian 12 packages (run as root).
# Idempotent: packages already present are skipped quickly.
set -euo pipefail

packages=(
  build-essential cmake git pkg-config
  libeigen3-dev libopencv-dev libceres-dev libassimp-dev libqhull-dev
  nlohmann-json3-dev libcli11-dev libfmt-dev libspdlog-dev libnanoflann-dev libdeflate-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  pybind11-dev python3-dev python3-numpy python3-pytest
  clang-16 libfuzzer-16-dev libclang-rt-16-dev clang-tidy-16
  libtorch-dev libopenblas-dev
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -gt 0 ]; then
  echo "grcpose: installing ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq || echo "grcpose: apt-get update failed; trying the cached package lists" >&2
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
