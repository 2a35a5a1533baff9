#!/usr/bin/env bash
# Fresh Debian 12 machine -> a distance image of the default scene, served:
# installs, builds, generates the default factory scene (if not there yet),
# starts the server (ssdfd) on an ephemeral loopback port, asks it for the
# scene info and a distance image with the default camera through the client
# (ssdf-client), then stops the server.
# Outputs: out/distance.npy, out/nearest_id.npy, out/color.png, out/stats.json,
# out/clearance.{json,csv} (object pairs closer than the 100 mm threshold).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
scene=scenes/factory-default
if [ ! -f "$scene/scene.json" ]; then
  build/bin/ssdf-data generate-factory --out "$scene" --triangles 200000 --seed 1
fi
build/bin/ssdf-data check "$scene"

# The server, in the background; its first stdout line names the port.
log=$(mktemp -d)
mkfifo "$log/stdout"
build/bin/ssdfd --scene "$scene" --listen 127.0.0.1:0 >"$log/stdout" 2>"$log/ssdfd.log" &
server_pid=$!
stop_server() {
  if kill -0 "$server_pid" 2>/dev/null; then
    kill -TERM "$server_pid" 2>/dev/null || true
    wait "$server_pid" 2>/dev/null || true
  fi
  rm -rf "$log"
}
trap stop_server EXIT
exec 3<"$log/stdout"
address=
while IFS= read -r -t 120 line <&3; do
  case "$line" in
    "ssdfd: listening on "*) address=${line#ssdfd: listening on }; break ;;
  esac
done
if [ -z "$address" ]; then
  echo "run-main-job: ssdfd did not start; its log:" >&2
  cat "$log/ssdfd.log" >&2
  exit 1
fi
# Keep draining the server's stdout so it never blocks on a full pipe.
cat <&3 >/dev/null &
echo "ssdfd listening on $address"

build/bin/ssdf-client --server "$address" info
build/bin/ssdf-client --server "$address" render --camera "$scene/cameras/default.json" \
  --kernel grid --radius 1.0 --threshold 100 --out out
echo "distance image: out/color.png (stats: out/stats.json, clearance: out/clearance.csv)"
