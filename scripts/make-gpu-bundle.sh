#!/usr/bin/env bash
# make-gpu-bundle.sh — a self-contained bundle for scripts/gpu-check.sh on a
# bare x86-64 machine with an NVIDIA driver and no network (docs/gpu-check.md):
#   bin/          ssdf-render, bench_table1, bench_vgr, test_ssdf and, where
#                 built, bench_capture (stripped)
#   lib/          every shared library they need that is not the host's own
#                 (found with ldd; the host's: glibc, the GL/EGL/GLX loaders
#                 and the GPU driver's libraries)
#   lib/glvnd/    the vendor-neutral glvnd loaders (libEGL, libOpenGL, libGL,
#                 libGLX, libGLdispatch), used only where the host has none
#   scenes/       factory-default (200 k triangles, seed 1) and, where
#                 assimp-testmodels is installed, the 2CylinderEngine
#   gpu-check.sh, MANIFEST.txt (commit, sizes, sha256 of every file)
# and DIR.tar.gz beside it. Both must stay within 64 MiB (the device tool
# carries at most that with the working tree); the script fails otherwise.
#
# usage: scripts/make-gpu-bundle.sh [--build DIR] [--out DIR]
#   --build DIR  the build tree (default build/); its bin/ must hold the
#                programs above and ssdf-data (ninja -C build ssdf-render
#                bench_table1 bench_vgr test_ssdf ssdf-data)
#   --out DIR    the bundle directory (default gpu-bundle/, ignored by git)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=$root/build
out=$root/gpu-bundle
while [ $# -gt 0 ]; do
  case $1 in
    --build) build=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "make-gpu-bundle.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
programs=(ssdf-render bench_table1 bench_vgr test_ssdf)
[ -x "$build/bin/bench_capture" ] && programs+=(bench_capture)  # the capture walk (optional)
for p in "${programs[@]}" ssdf-data; do
  if [ ! -x "$build/bin/$p" ]; then
    echo "make-gpu-bundle.sh: $build/bin/$p missing: ninja -C $build ${programs[*]} ssdf-data" >&2
    exit 2
  fi
done
limit=$((64 * 1024 * 1024))

# The host's own libraries, never bundled: glibc and its loader, the GL /
# EGL / GLX / GLES loaders and dispatch (glvnd), the GPU driver's libraries.
host_lib() {
  case $1 in
    ld-linux*|linux-vdso*|libc.so*|libm.so*|libmvec.so*|libpthread.so*|libdl.so*|librt.so*|libresolv.so*|\
    libutil.so*|libanl.so*|libnsl.so*|libnss_*|libBrokenLocale.so*|libthread_db.so*|\
    libGL.so*|libGLX*.so*|libEGL*.so*|libGLES*.so*|libGLdispatch.so*|libOpenGL.so*|\
    libnvidia*|libcuda*) return 0 ;;
  esac
  return 1
}

rm -rf "$out"
mkdir -p "$out/bin" "$out/lib/glvnd" "$out/scenes"
for p in "${programs[@]}"; do
  objcopy --strip-debug "$build/bin/$p" "$out/bin/$p"
done

# The closure of the programs' libraries, by ldd (which follows the
# libraries' own needs); a library ldd cannot find is an error here rather
# than on the device.
declare -A seen=()
while read -r name path; do
  [ -n "$name" ] || continue
  if [ "$path" = "not" ]; then
    echo "make-gpu-bundle.sh: ldd cannot find $name" >&2
    exit 1
  fi
  host_lib "$name" && continue
  [ -n "${seen[$name]:-}" ] && continue
  seen[$name]=1
  # Copied under its soname, the link target's content (strip-unneeded is a
  # no-op for Debian's already-stripped libraries).
  objcopy --strip-unneeded "$(readlink -f "$path")" "$out/lib/$name"
done < <(for p in "${programs[@]}"; do ldd "$build/bin/$p"; done |
         awk '/=>/ { print $1, $3 } /not found/ { print $1, "not" }' | sort -u)

# Loaded with dlopen, so ldd does not list them: TBB's scalable allocator.
for extra in libtbbmalloc.so.2 libtbbmalloc_proxy.so.2; do
  f=$(/sbin/ldconfig -p | awk -v n="$extra" '$1 == n { print $NF; exit }')
  [ -n "$f" ] && [ -z "${seen[$extra]:-}" ] && objcopy --strip-unneeded "$(readlink -f "$f")" "$out/lib/$extra"
done

# The glvnd loaders (libepoxy dlopens libEGL.so.1 and libOpenGL.so.0 /
# libGL.so.1), for a host without them; gpu-check.sh appends lib/glvnd to
# LD_LIBRARY_PATH only when ldconfig knows no libEGL.so.1.
for g in libEGL.so.1 libOpenGL.so.0 libGL.so.1 libGLX.so.0 libGLdispatch.so.0; do
  f=$(/sbin/ldconfig -p | awk -v n="$g" '$1 == n && /x86-64/ { print $NF; exit }')
  if [ -z "$f" ]; then
    echo "make-gpu-bundle.sh: $g not installed here (apt-get install libegl1 libopengl0 libgl1 libglx0)" >&2
    exit 1
  fi
  cp -L "$f" "$out/lib/glvnd/$g"
done

# Scenes: the programs' package format, written by this build's ssdf-data.
"$build/bin/ssdf-data" generate-factory --out "$out/scenes/factory-default" --triangles 200000 --seed 1 >/dev/null
engine_src=/usr/share/assimp/models/glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb
if [ -f "$engine_src" ]; then
  "$build/bin/ssdf-data" import "$engine_src" --out "$out/scenes/2CylinderEngine" >/dev/null
fi

cp "$root/scripts/gpu-check.sh" "$root/scripts/gpu_lib_audit.py" "$out/"
chmod +x "$out/gpu-check.sh"
{
  commit=$(git -C "$root" rev-parse --short HEAD 2>/dev/null || echo unknown)
  dirty=$(git -C "$root" status --porcelain --untracked-files=no 2>/dev/null | head -1)
  echo "ssdf gpu bundle, commit $commit${dirty:+ (with uncommitted changes)}, built $(date -u +%Y-%m-%dT%H:%M:%SZ) on $(. /etc/os-release && echo "$PRETTY_NAME")"
  echo
  (cd "$out" && find . -type f ! -name MANIFEST.txt | sort | while read -r f; do
     printf '%10d  %s  %s\n' "$(stat -c %s "$f")" "$(sha256sum "$f" | cut -c1-16)" "${f#./}"
   done)
} >"$out/MANIFEST.txt"

size=$(du -sb "$out" | cut -f1)
tar -C "$(dirname "$out")" -czf "$out.tar.gz" "$(basename "$out")"
tsize=$(stat -c %s "$out.tar.gz")
echo "bundle: $out ($((size / 1024 / 1024)) MiB, $(find "$out/lib" -maxdepth 1 -type f | wc -l) libraries), $out.tar.gz ($((tsize / 1024 / 1024)) MiB)"
if [ "$tsize" -gt "$limit" ]; then
  echo "make-gpu-bundle.sh: $out.tar.gz is over 64 MiB" >&2
  exit 1
fi
[ "$size" -gt "$limit" ] && echo "make-gpu-bundle.sh: note: the directory is over 64 MiB; carry the tarball" >&2
exit 0
