#!/usr/bin/env bash
# Regenerates ssdf_client/wire/ from protocol/schema/ssdf.fbs with flatc
# --python (the generated code is committed; CTest's python_wire_up_to_date
# checks it matches the schema). flatc emits the namespace as a top-level
# package `ssdf.wire`; imports are rewritten to `ssdf_client.wire` so the
# distribution owns a single top-level package.
# Usage: generate.sh [OUTDIR]   (default: this folder's ssdf_client/wire)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
schema="$here/../../protocol/schema/ssdf.fbs"
out=${1:-$here/ssdf_client/wire}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
flatc --python -o "$tmp" "$schema"
rm -rf "$out"
mkdir -p "$out"
for f in "$tmp"/ssdf/wire/*.py; do
  sed -e 's/from ssdf\.wire\./from ssdf_client.wire./g' "$f" > "$out/$(basename "$f")"
done
