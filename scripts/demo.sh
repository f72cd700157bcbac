#!/usr/bin/env bash
# Installs dependencies, builds and runs the main job.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j2 --target trail_odom
./build/tools/trail_odom jacobians
./build/tools/trail_odom demo --scene tunnel --out out/demo "$@"
