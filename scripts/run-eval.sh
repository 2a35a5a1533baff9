#!/usr/bin/env bash
# run-eval.sh — the accuracy evaluation (docs/eval/README.md).
#
# For the default factory scene and the real 2CylinderEngine model: generates
# or imports the package if missing, bakes the OpenVDB environment grid
# without the query object (if missing or baked for another query object),
# runs bench/eval_accuracy (every kernel vs the Embree geometric truth, the
# VDB column, error maps, error-vs-samples) and writes OUT/<scene>/:
# accuracy.md, accuracy.csv, error_vs_samples.csv, *.png, bake-vdb.log.
#
# usage: scripts/run-eval.sh [BUILD_DIR] [all|paper]     (default: build all)
#   paper: only the comparison with the paper's Table 1 (eval_accuracy
#   --paper-only; docs/eval/README.md "Comparison with the paper's Table 1"):
#   OUT/paper-factory (D = 0.5 m), OUT/paper-factory-d3 (D = 3 m, the paper's
#   Factory D taken literally), OUT/paper-engine (D = 40), OUT/paper-engine-r45
#   (D chosen so that the median projected radius is 45 px); no VDB bake.
# env:   SSDF_SCENES (default scenes/), SSDF_EVAL_OUT (default docs/eval/),
#        SSDF_EVAL_RES (default 400), SSDF_EVAL_QUICK=1 (fewer rows: smoke run),
#        SSDF_PAPER_TEXT (paper mode: the paper's text, quoted; default
#        shared/paper/ssdf-paper.txt beside the repository)
# Needs the targets ssdf-data and eval_accuracy in BUILD_DIR/bin.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build}
mode=${2:-all}
case $mode in all|paper) ;; *) echo "run-eval.sh: mode must be all or paper, not '$mode'" >&2; exit 2 ;; esac
bin=$build/bin
scenes=${SSDF_SCENES:-$root/scenes}
out=${SSDF_EVAL_OUT:-$root/docs/eval}
res=${SSDF_EVAL_RES:-400}
quick=()
[ "${SSDF_EVAL_QUICK:-0}" = 1 ] && quick=(--quick --skip-naive)
engine_src=/usr/share/assimp/models/glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb
paper_text=${SSDF_PAPER_TEXT:-$(cd "$root/.." && pwd)/shared/paper/ssdf-paper.txt}
paper_args=()  # the paper's own figures are quoted only when its text is here
[ -f "$paper_text" ] && paper_args=(--paper-text "$paper_text")

for tool in ssdf-data eval_accuracy; do
  if [ ! -x "$bin/$tool" ]; then
    echo "run-eval.sh: $bin/$tool missing: ninja -C $build ssdf-data eval_accuracy" >&2
    exit 2
  fi
done
mkdir -p "$scenes" "$out"

# bake DIR BAND_M VOXEL_MM QUERY_ID: the environment grid without the query
# object; re-baked unless the last bake log says it was made with exactly
# these options (the log goes into the evaluation output).
bake() {
  local dir=$1 band=$2 voxel=$3 query=$4 stamp="band $2 voxel $3 exclude $4"
  if [ -f "$dir/distance.vdb" ] && [ -f "$dir/bake-vdb.log" ] && head -1 "$dir/bake-vdb.log" | grep -qx "# $stamp"; then
    echo "== $dir: distance.vdb up to date ($stamp)"
    return
  fi
  echo "== $dir: bake-vdb ($stamp)"
  { echo "# $stamp"; "$bin/ssdf-data" bake-vdb "$dir" --band-m "$band" --voxel-mm "$voxel" --exclude "$query"; } \
    > "$dir/bake-vdb.log.tmp" 2>&1 || { cat "$dir/bake-vdb.log.tmp" >&2; exit 1; }
  mv "$dir/bake-vdb.log.tmp" "$dir/bake-vdb.log"
}

factory=$scenes/factory-default
if [ ! -f "$factory/scene.json" ]; then
  "$bin/ssdf-data" generate-factory --out "$factory" --triangles 200000 --seed 1
fi
engine=$scenes/2CylinderEngine
if [ ! -f "$engine/scene.json" ]; then
  "$bin/ssdf-data" import "$engine_src" --out "$engine"
fi

if [ "$mode" = paper ]; then
  # paper NAME SCENE LABEL ARGS...: one --paper-only run into OUT/NAME.
  paper() {
    local name=$1 dir=$2 lab=$3
    shift 3
    echo "== $name"
    mkdir -p "$out/$name"
    # stdout is accuracy.md again; stderr kept only if the run fails
    "$bin/eval_accuracy" --scene "$dir" --label "$lab" --res "$res" --paper-only "${paper_args[@]}" \
      --out "$out/$name" "$@" "${quick[@]}" \
      > /dev/null 2> "$out/$name/stderr.log" || { cat "$out/$name/stderr.log" >&2; exit 1; }
    [ -s "$out/$name/stderr.log" ] || rm -f "$out/$name/stderr.log"
  }
  paper paper-factory "$factory" "factory-default (200k triangles, seed 1)" --radius 0.5
  paper paper-factory-d3 "$factory" "factory-default (200k triangles, seed 1)" --radius 3
  paper paper-engine "$engine" "2CylinderEngine (assimp-testmodels, 67 parts)" --radius 40
  paper paper-engine-r45 "$engine" "2CylinderEngine (assimp-testmodels, 67 parts)" --paper-radius-px 45
  echo "== results: $out/paper-*/accuracy.md"
  exit 0
fi

# --- the default factory scene: D = 0.5 m, T = 50 mm, query object car_body_02
car=$("$bin/ssdf-data" info "$factory" --json | python3 -c \
  'import json,sys; print(next(o["id"] for o in json.load(sys.stdin)["objects"] if o["name"] == "car_body_02"))')
bake "$factory" 0.5 50 "$car"
mkdir -p "$out/factory"
grep -v '^\[' "$factory/bake-vdb.log" > "$out/factory/bake-vdb.log"   # drop progress lines
# exact-image is left out here: at 400^2 with D = 0.5 m it ran ~7 min on
# llvmpipe and then stopped at the driver's loop-iteration cap (kernel_exact
# has no resumption); grid — exact over the same A-buffer — is the image-space
# reference instead. The naive grid is as slow: left out too.
"$bin/eval_accuracy" --scene "$factory" --label "factory-default (200k triangles, seed 1)" --radius 0.5 \
  --no-exact --skip-naive --threshold-mm 50 --res "$res" --query-object "$car" --vdb-log "$out/factory/bake-vdb.log" \
  --out "$out/factory" "${quick[@]}"

# --- the 2CylinderEngine (Khronos glTF sample via assimp-testmodels), parts as
# objects. Its coordinates are millimetres in the source but glTF says metres,
# and the importer keeps them as metres (data_tools/import.hpp): the engine is
# ~743 "m" long. D = 40 (5 % of its length), T = 10, query object body_2 (a
# cylinder block), camera framing its bounds (written to OUT/engine/camera.json).
block=$("$bin/ssdf-data" info "$engine" --json | python3 -c \
  'import json,sys; print(next(o["id"] for o in json.load(sys.stdin)["objects"] if o["name"] == "body_2"))')
bake "$engine" 40 2000 "$block"
mkdir -p "$out/engine"
grep -v '^\[' "$engine/bake-vdb.log" > "$out/engine/bake-vdb.log"
"$bin/eval_accuracy" --scene "$engine" --label "2CylinderEngine (assimp-testmodels, 67 parts)" --radius 40 \
  --threshold-mm 10000 --res "$res" --query-object "$block" --vdb-log "$out/engine/bake-vdb.log" \
  --out "$out/engine" "${quick[@]}"

echo "== results: $out/factory/accuracy.md, $out/engine/accuracy.md"
