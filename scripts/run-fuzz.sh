#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (tests/fuzz; -DSSDF_FUZZ=ON) and
# runs each for a bounded time: fuzz_frame (frame decoder + every payload
# verifier and value check) from a seed corpus of valid frames, fuzz_import
# (glTF/GLB, OBJ, PLY, STL parsers) from small real models of
# assimp-testmodels, fuzz_import_cad (the STEP path through OpenCASCADE and
# the IFC helper's record stream) from STEP files written by OCCT and a
# stream recorded from the IFC helper. A crash, leak, UB report or timeout fails the script and
# leaves the reproducer in BUILD/fuzz-artifacts/ (replay: BUILD/bin/fuzz_X FILE).
#
# usage: scripts/run-fuzz.sh [BUILD_DIR]     (default: build-fuzz)
# env:   SSDF_FUZZ_SECONDS (per target, default 60), SSDF_FUZZ_SEED (default 1:
#        CI runs are reproducible; set another seed, or 0 for a random one, to explore)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build-fuzz}
seconds=${SSDF_FUZZ_SECONDS:-60}
cxx=$(command -v clang++-14 || command -v clang++ || true)
cc=$(command -v clang-14 || command -v clang || true)
if [ -z "$cxx" ] || [ -z "$cc" ]; then
  echo "run-fuzz.sh: clang not found (scripts/install-deps.sh installs clang-14 + libfuzzer-14-dev)" >&2
  exit 2
fi
# -O1 -g1 (line tables), as the sanitized build: what libFuzzer's docs
# recommend, and far less compile and link time on the 2-core CI machine.
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_FLAGS="-O1 -g1" -DCMAKE_C_FLAGS="-O1 -g1" \
  -DCMAKE_C_COMPILER="$cc" -DCMAKE_CXX_COMPILER="$cxx" -DSSDF_FUZZ=ON -DSSDF_BUILD_BENCH=OFF >/dev/null
ninja -C "$build" fuzz_frame fuzz_frame_seeds fuzz_import fuzz_import_cad fuzz_import_cad_seeds

art="$build/fuzz-artifacts"
mkdir -p "$art"
# Leaks count as failures; timeouts (-timeout) too: a decoder must never spin.
common=(-max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -seed="${SSDF_FUZZ_SEED:-1}" -print_final_stats=1
  -artifact_prefix="$art/")

corpus="$build/fuzz-corpus/frame"
rm -rf "$corpus" && mkdir -p "$corpus"
"$build/bin/fuzz_frame_seeds" "$corpus"
echo "run-fuzz.sh: fuzz_frame for ${seconds}s"
"$build/bin/fuzz_frame" "${common[@]}" -max_len=4096 "$corpus"

corpus="$build/fuzz-corpus/import"
rm -rf "$corpus" && mkdir -p "$corpus"
models=/usr/share/assimp/models
n=0
# Seeds: format byte (0 .glb, 1 .gltf, 2 .obj, 3 .ply, 4 .stl) + a small real file.
for spec in "0:glb" "1:gltf" "2:obj" "3:ply" "4:stl"; do
  byte=${spec%%:*}
  ext=${spec#*:}
  while IFS= read -r f; do
    { printf "\\x0$byte"; cat "$f"; } >"$corpus/seed_$n"
    n=$((n + 1))
  done < <(find "$models" -iname "*.$ext" -size -24k 2>/dev/null | sort | head -n 6)
done
echo "run-fuzz.sh: fuzz_import for ${seconds}s from $n seeds"
"$build/bin/fuzz_import" "${common[@]}" -max_len=65536 "$corpus"
corpus="$build/fuzz-corpus/import_cad"
rm -rf "$corpus" && mkdir -p "$corpus"
"$build/bin/fuzz_import_cad_seeds" "$corpus"
# IFC stream seeds: the helper's own output for the test model (byte 1 = the
# stream entry), when the virtual environment exists (scripts/install-deps.sh).
venv_python=${SSDF_VENV_DIR:-$root/.venv}/bin/python3
if [ -x "$venv_python" ]; then
  "$venv_python" "$root/tests/data_tools/ifc_author.py" "$corpus/model.ifc"
  { printf "\x01"; "$venv_python" "$root/data_tools/python/ifc_export.py" "$corpus/model.ifc" 0.001 0.5 1; } \
    >"$corpus/seed_ifc_stream"
  rm -f "$corpus/model.ifc"
else
  echo "run-fuzz.sh: $venv_python missing: no IFC stream seed (scripts/install-deps.sh makes it)" >&2
fi
echo "run-fuzz.sh: fuzz_import_cad for ${seconds}s"
"$build/bin/fuzz_import_cad" "${common[@]}" -max_len=65536 "$corpus"
# The STEP reader runs in a forked child (OCCT 7.6 segfaults on some
# malformed entities; the import reports that as a failed job): a sanitizer
# report from our code in that child writes an artefact but cannot fail the
# parent, so the artefacts decide.
if compgen -G "$art/crash-*" >/dev/null || compgen -G "$art/leak-*" >/dev/null; then
  echo "run-fuzz.sh: fuzz_import_cad: a forked reader reported a defect: $(ls "$art" | head -n 3)" >&2
  exit 1
fi
echo "run-fuzz.sh: no crash, leak, UB or timeout in ${seconds}s per target"
