#!/usr/bin/env bash
# Installs the Debian packages trail-odom needs. Idempotent: prints nothing and touches
# nothing when every package is already present.
#   scripts/install-deps.sh          core build + tests (+ plots)
#   scripts/install-deps.sh --bench  also the peers used only by bench/ (Ceres)
#   scripts/install-deps.sh --fuzz   also clang + libFuzzer for tests/fuzz (scripts/fuzz.sh)
set -euo pipefail

pkgs=(build-essential cmake pkg-config
      libeigen3-dev libsuitesparse-dev libtbb-dev catch2 libnanoflann-dev
      libyaml-cpp-dev libcli11-dev libbenchmark-dev
      librosbag-storage-dev libfastcdr-dev libsqlite3-dev libzstd-dev liblz4-dev
      python3 python3-matplotlib)
if [[ "${1:-}" == "--bench" ]]; then
  pkgs+=(libceres-dev)
fi
if [[ "${1:-}" == "--fuzz" ]]; then
  pkgs+=(clang libclang-rt-dev)
fi

missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[[ ${#missing[@]} -eq 0 ]] && exit 0

echo "install-deps: installing ${missing[*]}" >&2
SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
