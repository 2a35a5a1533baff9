#!/usr/bin/env bash
# The protocol and server tests under AddressSanitizer + UndefinedBehavior-
# Sanitizer (-DSSDF_SANITIZE=ON): test_protocol (frame decoder, verifiers,
# mutation loop) and test_server (the server logic over real sockets with the
# fake backend, and the real ssdfd binary, itself sanitized, with the real
# renderer on llvmpipe). Any ASan/UBSan report fails the run.
#
# LeakSanitizer is off for the ssdfd child processes only: Mesa's llvmpipe
# keeps driver-global allocations (shader cache, LLVM) alive until exit,
# which LSan reports as leaks we cannot fix; the in-process server tests (no
# GL) keep leak detection on.
#
# usage: scripts/run-sanitized-tests.sh [BUILD_DIR]   (default: build-asan)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build-asan}
# -O1 -g1 (line tables): ASan's recommended optimisation, and about half the
# compile time of -O2 -g on the 2-core CI machine.
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_FLAGS="-O1 -g1" -DCMAKE_C_FLAGS="-O1 -g1" \
  -DSSDF_SANITIZE=ON -DSSDF_BUILD_BENCH=OFF >/dev/null
ninja -C "$build" test_protocol test_server ssdfd
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=0:strict_string_checks=1
"$build/bin/test_protocol" --gtest_brief=1
"$build/bin/test_server" --gtest_brief=1 --gtest_filter='ServerLogic.*:ServerHealth.*:ServerClearance.*:JobQueue.*:PendingJobs.*'
# The --http listener (Boost.Beast on its own io_context), leak detection on:
# handlers still queued after its thread ended hold its State, which owns the
# io_context that holds them (a shared_ptr cycle LeakSanitizer reported: 70
# allocations). ~HttpListener runs what is queued (restart + poll), which
# breaks the cycle; without that poll this run fails (docs/architecture.md §11).
"$build/bin/test_server" --gtest_brief=1 --gtest_filter='HttpServer.*'
ASAN_OPTIONS=detect_leaks=0:strict_string_checks=1 "$build/bin/test_server" --gtest_brief=1 --gtest_filter='Ssdfd.*'
echo "run-sanitized-tests.sh: protocol + server tests clean under ASan/UBSan"
