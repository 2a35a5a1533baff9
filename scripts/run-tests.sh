#!/usr/bin/env bash
# Fresh Debian 12 machine -> passing tests: installs the Debian packages,
# builds, runs the CTest suite (GL tests on Mesa llvmpipe through EGL
# surfaceless; no GPU or display needed).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
ctest --test-dir build --output-on-failure -j2 --timeout 600
