#!/usr/bin/env bash
# The README's first command: installs what is missing (Debian packages), builds
# grainmesh, and runs the pipeline on a built-in synthetic demo dataset
# (a Voronoi polycrystal with every 5th slice segmented and a noisy grey guide).
# Outputs land in demo-out/ (or the folder given as the first argument).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-demo-out}"
bash scripts/setup.sh
bash scripts/build.sh
gm=build/src/grainmesh
mkdir -p "$out"
echo "== synth: 128x128x41 Voronoi, 400 grains, every 5th slice kept"
$gm synth voronoi --size 128x128x41 --grains 400 --keep-every 5 --seed 7 -o "$out/voronoi.h5"
echo "== info"
$gm info "$out/voronoi.sparse.h5"
echo "== ingest into a sparse VDB"
$gm ingest "$out/voronoi.sparse.h5" -o "$out/voronoi.sparse.vdb"
echo "== run the whole pipeline (config/demo.toml): interpolate, per-facet extract + simplify, glue, simplify, verify"
$gm run config/demo.toml --set "input.path=\"$out/voronoi.sparse.h5\"" --set "output.folder=\"$out/run\""
echo "demo outputs in $out/:"
ls -la "$out" "$out/run"
