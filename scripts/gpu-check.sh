#!/usr/bin/env bash
# gpu-check.sh — the checks and benchmarks that need a real GPU (issue 16,
# docs/gpu-check.md), in one run of at most ~8 minutes that writes its
# results as files:
#   * env            driver, GL renderer, which EGL/GL loaders were used
#   * grid-exact     ssdf-render grid == exact-image, bit for bit (distance
#                    and nearest id), on the factory view, per capture backend
#   * capture-equiv  the grid image of each other capture vs the raster one
#   * stencil        the stencil-routed A-buffer is exact on this driver (its
#                    start-up self-test, stats.json stencil_exact) and gives
#                    the same images as two-pass and linked lists
#   * gl-tests       test_ssdf's GL suites on this driver (if bundled)
#   * directed       the directed kernel vs the Embree directed truth
#   * table1         the paper's Table 1 (bench_table1) at 400^2 and 800^2
#   * cold-frame     bench_vgr: data-cold first frame (1 M, 4 M, 16 M
#                    factories generated on the spot), culling, dynamics
#   * capture-walk   bench_capture (if bundled): the camera walk with the
#                    raster and the ray-cast capture paired, their ratios
# Capture backends: --capture raster,rays (default). A binary that does not
# know `--capture` yet runs raster only and every rays step is SKIPPED with
# that reason.
#
# usage: gpu-check.sh [--out DIR] [--quick] [--capture LIST] [--bundle DIR] [--budget-s N] [--audit-libs]
#   --out DIR      results (default: $OUT if set, else ./gpu-check-out)
#   --quick        small sizes (a couple of minutes on llvmpipe): proves the
#                  bundle and the script, measures nothing worth quoting
#   --capture L    comma-separated capture backends (raster, rays, auto)
#   --bundle DIR   a bundle from scripts/make-gpu-bundle.sh (default: the
#                  directory this script lies in if it holds bin/, else
#                  gpu-bundle/ or build/ beside scripts/)
#   --budget-s N   wall-clock budget (default 480): a step that would start
#                  after it is SKIPPED; each step also has its own timeout
#   --audit-libs   record every shared object the programs load (LD_DEBUG)
#                  and FAIL the step `libs` if one that a bundled program or
#                  library needs came from outside the bundle without being
#                  the host's (glibc, GL/EGL loaders, the driver and what the
#                  driver itself loads): gpu_lib_audit.py
# Results in DIR (few files, for the device tool's 8-file limit):
#   summary.md     the check table, then every benchmark's own tables
#   results.tsv    step, capture, status (PASS FAIL SKIP INFO), seconds, note
#   log.txt        every command with its stdout and stderr
#   raw.tar.gz     the render outputs and stats.json files of every step
# Exit status: 0 when no step FAILED, 1 otherwise, 2 on bad usage.
set -uo pipefail

out=${OUT:-$PWD/gpu-check-out}
quick=0
captures=raster,rays
bundle=
budget=480
audit=0
while [ $# -gt 0 ]; do
  case $1 in
    --out) out=$2; shift 2 ;;
    --quick) quick=1; shift ;;
    --capture) captures=$2; shift 2 ;;
    --bundle) bundle=$2; shift 2 ;;
    --budget-s) budget=$2; shift 2 ;;
    --audit-libs) audit=1; shift ;;
    -h|--help) sed -n '2,/^set -uo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "gpu-check.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
case $budget in ''|*[!0-9]*) echo "gpu-check.sh: --budget-s takes whole seconds" >&2; exit 2 ;; esac

here=$(cd "$(dirname "$0")" && pwd)
if [ -z "$bundle" ]; then
  if [ -d "$here/bin" ]; then bundle=$here
  elif [ -d "$here/../gpu-bundle/bin" ]; then bundle=$(cd "$here/../gpu-bundle" && pwd)
  elif [ -d "$here/../build/bin" ]; then bundle=$(cd "$here/../build" && pwd)
  else echo "gpu-check.sh: no bundle (pass --bundle DIR; scripts/make-gpu-bundle.sh makes one)" >&2; exit 2
  fi
fi
bundle=$(cd "$bundle" && pwd)
bin=$bundle/bin
[ -x "$bin/ssdf-render" ] || { echo "gpu-check.sh: $bin/ssdf-render missing" >&2; exit 2; }

mkdir -p "$out"
out=$(cd "$out" && pwd)
work=$(mktemp -d "${TMPDIR:-/tmp}/gpu-check.XXXXXX")
trap 'rm -rf "$work"' EXIT
log=$out/log.txt
tsv=$out/results.tsv
: >"$log"
printf 'step\tcapture\tstatus\tseconds\tnote\n' >"$tsv"
sections=$work/sections.md
: >"$sections"
t_start=$(date +%s)

say() { echo "$*" | tee -a "$log" >&2; }

# --- libraries: the bundle's own, the host's driver ------------------------
# The bundle's lib/ comes first. Its lib/glvnd/ (the vendor-neutral EGL/GL
# loaders) is used only where the host has none: the driver's vendor library
# (libEGL_nvidia, Mesa) always comes from the host.
if [ -d "$bundle/lib" ]; then
  export LD_LIBRARY_PATH=$bundle/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}
  if ! /sbin/ldconfig -p 2>/dev/null | grep -q 'libEGL\.so\.1 ' && [ -d "$bundle/lib/glvnd" ]; then
    export LD_LIBRARY_PATH=$LD_LIBRARY_PATH:$bundle/lib/glvnd
    say "host has no libEGL.so.1: using the bundle's glvnd loaders"
  fi
fi
# NVIDIA's EGL vendor file where the device image keeps it (docs/gpu-check.md).
if [ -z "${__EGL_VENDOR_LIBRARY_FILENAMES:-}" ] && [ -f /usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json ] &&
   [ ! -f /usr/share/glvnd/egl_vendor.d/10_nvidia.json ]; then
  export __EGL_VENDOR_LIBRARY_FILENAMES=/usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json
fi

# --- sizes -------------------------------------------------------------------
if [ $quick = 1 ]; then
  res_exact=48 res_stencil=96 res_directed=96 table_res=64 table_reps=1 vgr_size="96 72" gl_filter='DirectedSolid.*:ShaderInterface.*'
else
  res_exact=256 res_stencil=400 res_directed=400 table_res=400,800 table_reps=3 vgr_size="320 240"
  gl_filter='ABuffer.*:Modes/*:Kernels.*:Subpixel*:DirectedSolid.*:ShaderInterface*:GridOctree.*'
fi

# --- the scene ---------------------------------------------------------------
factory=$bundle/scenes/factory-default
if [ ! -f "$factory/scene.json" ]; then
  if [ -x "$bin/ssdf-data" ]; then
    factory=$work/factory-default
    "$bin/ssdf-data" generate-factory --out "$factory" --triangles 200000 --seed 1 >>"$log" 2>&1
  else
    echo "gpu-check.sh: no scenes/factory-default in the bundle and no ssdf-data to make it" >&2
    exit 2
  fi
fi
engine=$bundle/scenes/2CylinderEngine
[ -f "$engine/scene.json" ] || engine=

# --- capture backends ----------------------------------------------------------
knows_capture() { "$bin/$1" --help 2>&1 | grep -q -- '--capture'; }
IFS=, read -r -a capture_list <<<"$captures"
for c in "${capture_list[@]}"; do
  case $c in raster|rays|auto) ;; *) echo "gpu-check.sh: unknown capture backend '$c' (raster, rays, auto)" >&2; exit 2 ;; esac
done
# capture_args TOOL CAPTURE: prints TOOL's arguments for that backend, or
# the reason it cannot run it and returns 1.
capture_args() {
  if knows_capture "$1"; then echo "--capture $2"; return 0; fi
  if [ "$2" = raster ]; then return 0; fi  # the only backend there was before --capture
  echo "$1 has no --capture option yet (raster only)"
  return 1
}

failed=0
record() {  # STEP CAPTURE STATUS SECONDS NOTE
  printf '%s\t%s\t%s\t%s\t%s\n' "$1" "$2" "$3" "$4" "$5" >>"$tsv"
  [ "$3" = FAIL ] && failed=1
  say "[$3] $1${2:+ ($2)}: $5 (${4} s)"
  write_summary
}
write_summary() {
  {
    echo "# GPU check — $(date -u +%Y-%m-%dT%H:%M:%SZ)"
    echo
    echo "bundle: \`$bundle\` ($(cat "$bundle/MANIFEST.txt" 2>/dev/null | head -1))  "
    echo "renderer: ${renderer:-unknown}  "
    echo "mode: $([ $quick = 1 ] && echo quick || echo full), captures: $captures, elapsed: $(( $(date +%s) - t_start )) s of $budget s"
    echo
    echo "| step | capture | status | s | note |"
    echo "|---|---|---|---|---|"
    tail -n +2 "$tsv" | awk -F'\t' '{printf "| %s | %s | %s | %s | %s |\n", $1, $2, $3, $4, $5}'
    echo
    cat "$sections"
  } >"$out/summary.md.tmp" && mv "$out/summary.md.tmp" "$out/summary.md"
}
# run_step TIMEOUT_S LOGNAME CMD...: runs with a timeout, output to the log
# and to $work/LOGNAME.out; returns the command's status (124 timeout).
run_step() {
  local limit=$1 name=$2
  shift 2
  local left=$(( budget - ($(date +%s) - t_start) ))
  if [ "$left" -le 5 ]; then echo "out of time" >"$work/$name.out"; return 125; fi
  [ "$limit" -gt "$left" ] && limit=$left
  echo "\$ $*" >>"$log"
  local pre=()
  if [ $audit = 1 ]; then
    mkdir -p "$work/lddebug"
    pre=(env LD_DEBUG=files LD_DEBUG_OUTPUT="$work/lddebug/$name")
  fi
  timeout --kill-after=5 "$limit" "${pre[@]}" "$@" >"$work/$name.out" 2>&1
  local rc=$?
  case $rc in 124|137) echo "timed out after $limit s" >>"$work/$name.out" ;; esac
  cat "$work/$name.out" >>"$log"
  echo "(exit $rc)" >>"$log"
  return $rc
}
elapsed_since() { echo $(( $(date +%s) - $1 )); }
# out_of_time STEP CAPTURE: records the step as SKIPPED when less than 10 s
# of the budget is left.
out_of_time() {
  [ $(( budget - ($(date +%s) - t_start) )) -ge 10 ] && return 1
  record "$1" "$2" SKIP 0 "out of the ${budget} s budget"
  return 0
}
json_field() {  # FILE EXPR: a value from stats.json (python3 where there is one, else grep)
  if command -v python3 >/dev/null; then
    python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(eval(sys.argv[2], {'d': d}))" "$1" "$2" 2>/dev/null
  fi
}
render() {  # NAME TIMEOUT ARGS...: ssdf-render into $work/NAME
  local name=$1 limit=$2
  shift 2
  run_step "$limit" "$name" "$bin/ssdf-render" --scene "$factory" --out "$work/$name" -q "$@"
}
same_images() { cmp -s "$1/distance.npy" "$2/distance.npy" && cmp -s "$1/nearest_id.npy" "$2/nearest_id.npy"; }

# --- env -----------------------------------------------------------------------
t=$(date +%s)
{
  echo "## Environment"
  echo
  echo '```'
  uname -a
  command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader
  echo "LD_LIBRARY_PATH=$LD_LIBRARY_PATH"
  echo "__EGL_VENDOR_LIBRARY_FILENAMES=${__EGL_VENDOR_LIBRARY_FILENAMES:-}"
  echo "ssdf-render resolves:"
  ldd "$bin/ssdf-render" 2>&1 | sed 's/^/  /'
  echo '```'
  echo
} >>"$sections"
if render env 60 --kernel grid --width 64 --height 64; then
  renderer=$(json_field "$work/env/stats.json" "d['renderer']")
  [ -n "$renderer" ] || renderer=$(grep -o '"renderer": *"[^"]*"' "$work/env/stats.json" | sed 's/.*: *"//; s/"$//')
  record env "" INFO "$(elapsed_since $t)" "renderer: $renderer; platform: $(json_field "$work/env/stats.json" "d['platform']")"
else
  record env "" FAIL "$(elapsed_since $t)" "ssdf-render failed: $(tail -1 "$work/env.out")"
  renderer="(no GL context)"
fi
echo "GL renderer: $renderer" >>"$sections"
echo >>"$sections"

# --- grid == exact-image ---------------------------------------------------------
for c in "${capture_list[@]}"; do
  t=$(date +%s)
  out_of_time grid-exact "$c" && continue
  if ! ca=$(capture_args ssdf-render "$c"); then record grid-exact "$c" SKIP 0 "$ca"; continue; fi
  # shellcheck disable=SC2086
  if render "grid-$c" 120 --kernel grid --radius 1 --width $res_exact --height $res_exact $ca &&
     render "exact-$c" 240 --kernel exact-image --radius 1 --width $res_exact --height $res_exact $ca; then
    if same_images "$work/grid-$c" "$work/exact-$c"; then
      record grid-exact "$c" PASS "$(elapsed_since $t)" "${res_exact}², D = 1 m, with sub-pixel refinement: bit-identical distance and nearest id"
    else
      record grid-exact "$c" FAIL "$(elapsed_since $t)" "${res_exact}²: grid and exact-image differ"
    fi
  else
    record grid-exact "$c" FAIL "$(elapsed_since $t)" "a render failed or timed out: $(tail -1 "$work/exact-$c.out" 2>/dev/null)"
  fi
done

# --- ray-cast vs raster capture: the grid images of the step above -----------------------
for c in "${capture_list[@]}"; do
  [ "$c" = raster ] && continue
  [ -f "$work/grid-$c/distance.npy" ] && [ -f "$work/grid-raster/distance.npy" ] || continue
  t=$(date +%s)
  if same_images "$work/grid-$c" "$work/grid-raster"; then
    record capture-equiv "$c" PASS 0 "${res_exact}² grid: bit-identical to the raster capture"
  elif command -v python3 >/dev/null && python3 -c 'import numpy' 2>/dev/null; then
    # The issue's criterion: equal apart from edge pixels where the two fill
    # rules differ; distances within one pixel footprint at the visible depth
    # (the footprint is not known here: the share and the largest
    # difference are reported, the judgement is the reader's).
    note=$(python3 - "$work/grid-$c" "$work/grid-raster" <<'EOF'
import numpy as np, sys
a, b = (np.load(d + '/distance.npy') for d in sys.argv[1:3])
same = (a == b) | (np.isnan(a) & np.isnan(b)) | (np.isinf(a) & np.isinf(b) & (np.sign(a) == np.sign(b)))
fin = np.isfinite(a) & np.isfinite(b)
d = np.abs(a[fin] - b[fin])
print(f"{100.0 * same.mean():.2f} % of pixels identical, {(~same & ~fin).sum()} differ in kind (surface/clear); "
      f"finite in both: {100.0 * (d <= 1e-4).mean() if d.size else 100.0:.2f} % within 0.1 mm, "
      f"max |diff| {d.max() if d.size else 0:.4f} m, p99 {np.percentile(d, 99) if d.size else 0:.5f} m")
EOF
)
    record capture-equiv "$c" INFO "$(elapsed_since $t)" "${res_exact}² grid vs raster: $note"
  else
    record capture-equiv "$c" INFO 0 "${res_exact}² grid images differ from raster (no numpy to measure how much)"
  fi
done

# --- exact stencil capture (raster only) --------------------------------------------
t=$(date +%s)
ok=1
out_of_time stencil raster && ok=skip
[ $ok = 1 ] && for m in stencil two-pass list; do
  render "ab-$m" 120 --kernel grid --radius 1 --abuffer $m --width $res_stencil --height $res_stencil || ok=0
done
if [ $ok = skip ]; then :
elif [ $ok = 1 ]; then
  exact=$(json_field "$work/ab-stencil/stats.json" "d['abuffer']['stencil_exact']")
  misrouted=$(json_field "$work/ab-stencil/stats.json" "d['abuffer']['misrouted_pixels']")
  passes=$(json_field "$work/ab-stencil/stats.json" "d['abuffer']['passes']")
  same=no
  same_images "$work/ab-stencil" "$work/ab-two-pass" && same_images "$work/ab-list" "$work/ab-two-pass" && same=yes
  note="${res_stencil}²: self-test stencil_exact = $exact, misrouted pixels $misrouted, passes $passes; images identical to two-pass and list: $same"
  if [ "$exact" = True ] && [ "$same" = yes ]; then record stencil raster PASS "$(elapsed_since $t)" "$note"
  elif [[ $renderer == *llvmpipe* ]]; then record stencil raster INFO "$(elapsed_since $t)" "$note (llvmpipe: not exact on partially covered pixels, docs/architecture.md §8)"
  else record stencil raster FAIL "$(elapsed_since $t)" "$note"
  fi
else
  record stencil raster FAIL "$(elapsed_since $t)" "a render failed: $(tail -1 "$work/ab-stencil.out")"
fi

# --- test_ssdf's GL suites ---------------------------------------------------------
t=$(date +%s)
if out_of_time gl-tests ""; then :
elif [ -x "$bin/test_ssdf" ]; then
  if run_step 150 gl-tests "$bin/test_ssdf" --gtest_filter="$gl_filter" --gtest_brief=1; then
    record gl-tests "" PASS "$(elapsed_since $t)" "$(grep -E '^\[  PASSED  \]' "$work/gl-tests.out" | tail -1) ($gl_filter)"
  else
    record gl-tests "" FAIL "$(elapsed_since $t)" "$(grep -E 'FAILED|PASSED' "$work/gl-tests.out" | tr '\n' ' ' | cut -c1-300)"
  fi
else
  record gl-tests "" SKIP 0 "test_ssdf not in the bundle"
fi

# --- directed vs the Embree truth ---------------------------------------------------
for c in "${capture_list[@]}"; do
  t=$(date +%s)
  out_of_time directed "$c" && continue
  if ! ca=$(capture_args ssdf-render "$c"); then record directed "$c" SKIP 0 "$ca"; continue; fi
  # shellcheck disable=SC2086
  if render "dir-$c" 120 --kernel directed --radius 0.5 --width $res_directed --height $res_directed $ca &&
     render "dir-truth" 120 --kernel groundtruth --truth-of directed --radius 0.5 --width $res_directed --height $res_directed; then
    kms=$(json_field "$work/dir-$c/stats.json" "round(d['per_frame'][0]['kernel_ms'], 1)")
    if command -v python3 >/dev/null && python3 -c 'import numpy' 2>/dev/null; then
      note=$(python3 - "$work/dir-$c" "$work/dir-truth" <<'EOF'
import numpy as np, sys
k, t = (np.load(d + '/distance.npy') for d in sys.argv[1:3])
s = ~np.isnan(t) & ~np.isnan(k)
ft = s & np.isfinite(t)
both = ft & np.isfinite(k)
rel = np.abs(k[both] - t[both]) / np.maximum(t[both], 1e-6)
miss = (ft & ~np.isfinite(k)).sum() + (rel > 0.05).sum()
print(f"finite truth {ft.sum()} px, missed (clear or > 5 % off) {100.0 * miss / max(ft.sum(), 1):.1f} %, "
      f"median rel. err {100.0 * np.median(rel) if rel.size else 0:.2f} %")
EOF
)
    else
      note="no python3 with numpy here: images kept in raw.tar.gz"
    fi
    record directed "$c" INFO "$(elapsed_since $t)" "${res_directed}², D = 0.5 m, kernel $kms ms: $note"
  else
    record directed "$c" FAIL "$(elapsed_since $t)" "a render failed: $(tail -1 "$work/dir-$c.out")"
  fi
done

# --- Table 1 -------------------------------------------------------------------------
scene_args=(--scene "$factory" --radius 1)
[ -n "$engine" ] && scene_args+=(--scene "$engine" --radius 40)
for c in "${capture_list[@]}"; do
  t=$(date +%s)
  out_of_time table1 "$c" && continue
  if ! ca=$(capture_args bench_table1 "$c"); then record table1 "$c" SKIP 0 "$ca"; continue; fi
  # shellcheck disable=SC2086
  if run_step 200 "table1-$c" "$bin/bench_table1" "${scene_args[@]}" --res $table_res --exact-max-res 200 \
       --reps $table_reps $ca; then
    record table1 "$c" PASS "$(elapsed_since $t)" "--res $table_res --reps $table_reps (tables below)"
  else
    record table1 "$c" FAIL "$(elapsed_since $t)" "bench_table1 failed or timed out: $(tail -1 "$work/table1-$c.out")"
  fi
  { echo "## Table 1 ($c capture)"; echo; grep -v '^bench_table1: ' "$work/table1-$c.out"; echo; } >>"$sections"
  write_summary
done

# --- data-cold first frame (bench_vgr) ---------------------------------------------------
for c in "${capture_list[@]}"; do
  t=$(date +%s)
  out_of_time cold-frame "$c" && continue
  if ! ca=$(capture_args bench_vgr "$c"); then record cold-frame "$c" SKIP 0 "$ca"; continue; fi
  if [ $quick = 1 ]; then vgr_scenes=(--scene "$factory"); else vgr_scenes=(--generate); fi
  # shellcheck disable=SC2086
  if run_step 240 "vgr-$c" env TMPDIR="$work" "$bin/bench_vgr" "${vgr_scenes[@]}" --skip-all --size $vgr_size $ca; then
    record cold-frame "$c" PASS "$(elapsed_since $t)" "bench_vgr ${vgr_scenes[*]} --skip-all --size $vgr_size (tables below)"
  else
    record cold-frame "$c" FAIL "$(elapsed_since $t)" "bench_vgr failed or timed out: $(tail -1 "$work/vgr-$c.out")"
  fi
  { echo "## bench_vgr ($c capture)"; echo; grep -v '^bench_vgr: \|^generated ' "$work/vgr-$c.out"; echo; } >>"$sections"
  write_summary
done

# --- the capture walk: raster and rays paired (bench_capture) ----------------------------
t=$(date +%s)
if out_of_time capture-walk ""; then :
elif [ ! -x "$bin/bench_capture" ]; then
  record capture-walk "" SKIP 0 "bench_capture not in the bundle"
else
  if [ $quick = 1 ]; then walk=(--size 96 96 --frames 3); else walk=(--size 400 400 --frames 20); fi
  if run_step 150 capture-walk "$bin/bench_capture" --scene "$factory" "${walk[@]}"; then
    record capture-walk "" PASS "$(elapsed_since $t)" "bench_capture ${walk[*]} (tables below)"
  else
    record capture-walk "" FAIL "$(elapsed_since $t)" "bench_capture failed or timed out: $(tail -1 "$work/capture-walk.out")"
  fi
  { echo "## bench_capture (raster and rays paired)"; echo; cat "$work/capture-walk.out"; echo; } >>"$sections"
  write_summary
fi

# --- library audit -----------------------------------------------------------------------
if [ $audit = 1 ]; then
  t=$(date +%s)
  auditor=$here/gpu_lib_audit.py
  if command -v python3 >/dev/null && [ -f "$auditor" ]; then
    note=$(python3 "$auditor" "$bundle" "$work/lddebug" 2>&1 | tail -1)
    case $note in PASS*|FAIL*) ;; *) note="FAIL the audit itself failed: $note" ;; esac
    record libs "" "${note%% *}" "$(elapsed_since $t)" "${note#* }"
  else
    record libs "" SKIP 0 "no python3 (or no $auditor) to read the LD_DEBUG logs"
  fi
fi

# --- raw outputs -----------------------------------------------------------------------
(cd "$work" && find . -name '*.npy' -o -name 'stats.json' -o -name '*.out' | tar -czf "$out/raw.tar.gz" -T - 2>/dev/null)
write_summary
say "gpu-check: $( [ $failed = 0 ] && echo 'no step failed' || echo 'SOME STEPS FAILED'); results in $out (summary.md)"
exit $failed
