#!/usr/bin/env bash
# Configures and builds the project into build/ (Ninja, RelWithDebInfo).
# Extra arguments go to cmake's configure step (e.g. -DSSDF_SANITIZE=ON).
set -euo pipefail
cd "$(dirname "$0")/.."
# ccache, when installed, keeps rebuilds of a fresh checkout short (CI has none).
launcher=()
if command -v ccache >/dev/null 2>&1; then
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
fi
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo "${launcher[@]}" "$@"
cmake --build build
