#!/usr/bin/env bash
# Fresh Debian 12 machine -> passing tests: installs the Debian packages,
# builds, runs the CTest suite (GL tests on Mesa llvmpipe through EGL
# surfaceless; no GPU or display needed), then the sanitizer and fuzz runs.
set -euo pipefail
cd "$(dirname "$0")/.."
# Each phase's start and wall time on stderr: where the CI budget goes.
started=$SECONDS
phase() { echo "run-tests.sh: [$((SECONDS - started)) s] $*" >&2; }
phase "install-deps"
bash scripts/install-deps.sh
phase "build"
bash scripts/build.sh
phase "ctest"
ctest --test-dir build --output-on-failure -j2 --timeout 600
# Hostile-input hardening: the protocol + server tests under
# ASan/UBSan, then libFuzzer on the frame decoder and the importers for a
# bounded time (SSDF_FUZZ_SECONDS per target). SSDF_SKIP_HARDENING=1 skips
# both for a quick local run.
if [ "${SSDF_SKIP_HARDENING:-0}" != 1 ]; then
  phase "sanitized tests"
  bash scripts/run-sanitized-tests.sh
  phase "fuzz"
  SSDF_FUZZ_SECONDS=${SSDF_FUZZ_SECONDS:-30} bash scripts/run-fuzz.sh
fi
phase "done"
