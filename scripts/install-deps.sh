#!/usr/bin/env bash
# Installs every Debian package the project needs (Debian 12). Idempotent:
# apt-get skips what is already installed. Run as root (CI) or via sudo.
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive

packages=(
  # toolchain
  build-essential cmake ninja-build pkg-config git ca-certificates
  # libFuzzer targets (scripts/run-fuzz.sh): clang + its fuzzer runtime
  clang-14 libclang-rt-14-dev libfuzzer-14-dev
  # geometry / rendering stack (docs/architecture.md §8)
  libosd-dev libopenvdb-dev libboost-iostreams-dev libtbb-dev
  libembree-dev libglfw3-dev libglm-dev
  libegl-dev libegl1-mesa-dev libgl1-mesa-dri libepoxy-dev
  libdraco-dev libtinygltf-dev libstb-dev libmeshoptimizer-dev
  # STEP import (data_tools/src/import_step*.cpp): OpenCASCADE 7.6
  libocct-data-exchange-dev libocct-modeling-algorithms-dev
  # protocol / server / tools
  libflatbuffers-dev flatbuffers-compiler libasio-dev
  # ssdfd --http (Boost.Beast, headers) and the browser page bundled at build
  # time (client/web: esbuild; its FlatBuffers runtime via npm ci below)
  libboost-dev esbuild
  # the page's browser tests (tests/web): Chromium driven by Selenium
  chromium chromium-driver python3-selenium
  # BCF export of clearance findings (client/src/bcf.cpp)
  libzip-dev
  # GLSL validation at build time (ssdf/shaders)
  glslang-tools
  libcli11-dev nlohmann-json3-dev libspdlog-dev
  # tests, benchmarks, viewer CI
  libgtest-dev libbenchmark-dev xvfb xauth
  # real third-party test data
  assimp-testmodels
  # peak-memory figures in benchmarks (/usr/bin/time -v)
  time
  # replicas behind a load balancer (server/deploy/haproxy; its integration
  # test and bench/bench_scale)
  haproxy
  # Python client tests (client/python): pip for its PyPI packages below
  python3 python3-pip
  # IFC import: the virtual environment with ifcopenshell (below)
  python3-venv
)

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#packages[@]} packages present"
else
  echo "install-deps: installing ${#missing[@]} packages: ${missing[*]}"
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# Python client (client/python) and its tests: FlatBuffers runtime, numpy,
# pytest from PyPI. Debian 12's python3 is "externally managed" (PEP 668),
# hence --break-system-packages; the CTest skips if these are missing.
py_missing=()
# bcf-client (import name bcf): IfcOpenShell's BCF-XML reader, the
# independent check of the BCF files ssdf-client writes.
for m in flatbuffers numpy pytest bcf-client; do
  python3 -c "import ${m%-client}" 2>/dev/null || py_missing+=("$m")
done
if ((${#py_missing[@]})); then
  echo "install-deps: pip installing ${py_missing[*]}"
  $SUDO python3 -m pip install -q --break-system-packages "${py_missing[@]}" ||
    $SUDO python3 -m pip install -q "${py_missing[@]}"
fi

# The browser page's FlatBuffers runtime (client/web), pinned by its
# package-lock.json. Debian's nodejs/npm unless a node with npm is there.
if ! command -v npm >/dev/null 2>&1; then
  echo "install-deps: installing nodejs npm"
  $SUDO apt-get install -y -q --no-install-recommends nodejs npm
fi
web=$(cd "$(dirname "$0")/.." && pwd)/client/web
# Every package of the lock file installed at its locked version?
if python3 - "$web" <<'PY'
import json, os, sys
web = sys.argv[1]
lock = json.load(open(os.path.join(web, "package-lock.json")))
def installed(path, want):
    f = os.path.join(web, path, "package.json")
    return os.path.isfile(f) and json.load(open(f)).get("version") == want
sys.exit(0 if all(installed(p, v["version"]) for p, v in lock["packages"].items() if p) else 1)
PY
then
  echo "install-deps: client/web/node_modules matches package-lock.json"
else
  echo "install-deps: npm ci in client/web"
  (cd "$web" && npm ci --no-audit --no-fund --loglevel=error)
fi

# IFC import (data_tools/src/import_ifc.cpp): IfcOpenShell from PyPI in the
# project's own virtual environment, the interpreter the build fixes as
# SSDF_VENV_DIR (default: .venv at the repository root). Pinned: the helper
# (data_tools/python/ifc_export.py) and the IFC tests were written against it.
ifcopenshell_version=0.9.0.post1
venv=${SSDF_VENV_DIR:-$(cd "$(dirname "$0")/.." && pwd)/.venv}
if "$venv/bin/python3" -c "import importlib.metadata as m, sys; sys.exit(m.version('ifcopenshell') != '$ifcopenshell_version')" 2>/dev/null; then
  echo "install-deps: $venv has ifcopenshell $ifcopenshell_version"
else
  echo "install-deps: making $venv with ifcopenshell $ifcopenshell_version"
  [ -x "$venv/bin/python3" ] || /usr/bin/python3 -m venv "$venv"
  "$venv/bin/python3" -m pip install -q --disable-pip-version-check "ifcopenshell==$ifcopenshell_version"
fi
