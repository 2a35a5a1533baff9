#!/usr/bin/env bash
# Configures and builds the project into build/ (Ninja, RelWithDebInfo).
# Extra arguments go to cmake's configure step (e.g. -DSSDF_SANITIZE=ON).
set -euo pipefail
cd "$(dirname "$0")/.."
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo "$@"
cmake --build build
