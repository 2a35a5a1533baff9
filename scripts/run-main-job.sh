#!/usr/bin/env bash
# Fresh Debian 12 machine -> a distance image of the default scene:
# installs, builds, generates the default factory scene (if not there yet),
# prints its info and renders a distance image with the default camera.
# Outputs: out/distance.npy, out/nearest_id.npy, out/color.png, out/stats.json.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
scene=scenes/factory-default
if [ ! -f "$scene/scene.json" ]; then
  build/bin/ssdf-data generate-factory --out "$scene" --triangles 200000 --seed 1
fi
build/bin/ssdf-data check "$scene"
build/bin/ssdf-data info "$scene"
build/bin/ssdf-render --scene "$scene" --kernel grid --radius 1.0 --threshold 100 --out out
echo "distance image: out/color.png (stats: out/stats.json)"
