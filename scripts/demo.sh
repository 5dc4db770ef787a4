#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs Helio on the bundled Berlin tile.
# Outputs go to out/ (override with OUT=...).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${OUT:-$root/out}
"$root/scripts/install-deps.sh"
BUILD_DIR=${BUILD_DIR:-$root/build} "$root/scripts/build.sh" -DHELIO_BUILD_BENCH=ON
helio=${BUILD_DIR:-$root/build}/app/helio
mkdir -p "$out"

echo "== import the Berlin-Kreuzberg tile (CityGML LoD2) at 1 m"
"$helio" import "$root/assets/cities/berlin/kreuzberg_3910_5817.gml" --resolution 1 --out "$out/berlin"
"$helio" info "$out/berlin"
"$helio" export "$out/berlin" --out "$out/berlin.glb"

echo "== the five bundled Berlin files (295 buildings) as a city of 1 km tiles (docs/city.md)"
"$helio" import "$root/assets/cities/berlin" --tile-size 1000 --resolution 1 --out "$out/berlin-city"
"$helio" info "$out/berlin-city"
echo "== that city's shadow atlas for 2026-06-21 on 2 MPI ranks, questions to it, the city as glTF"
# As root OpenMPI must be told it may run; two ranks on two cores need --oversubscribe.
OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 mpirun --oversubscribe -np 2 \
  "$helio" atlas "$out/berlin-city" --start 2026-06-21T00:00+02:00 --end 2026-06-22T00:00+02:00 \
  --step 15m --out "$out/berlin-city-atlas"
"$helio" query "$out/berlin-city" --atlas "$out/berlin-city-atlas" sunlit 391500 5817500 60 \
  --time 2026-06-21T16:00+02:00
"$helio" query "$out/berlin-city" --atlas "$out/berlin-city-atlas" --frame wgs84 \
  sunlit 52.496829 13.401725 60 --time 2026-06-21T16:00+02:00
"$helio" export "$out/berlin-city" --out "$out/berlin-city.glb"

echo "== shadow atlas for 2026-06-21 (15 min slots), sun-hours map, shadow volumes at 16:00"
"$helio" atlas "$out/berlin" --start 2026-06-21T00:00:00+02:00 --end 2026-06-22T00:00:00+02:00 \
  --step 15m --out "$out/berlin-2026-06-21.atlas"
"$helio" info "$out/berlin-2026-06-21.atlas"
"$helio" sunhours "$out/berlin" --date 2026-06-21 --height 30 --out "$out/berlin-sunhours.png" \
  --csv "$out/berlin-sunhours.csv"
"$helio" shadow-volumes "$out/berlin" --time 2026-06-21T16:00:00+02:00 --out "$out/berlin-shadows-1600.glb"

echo "== plan the Berlin mission with every planner (table, compare.json, plots)"
"$helio" plan "$root/assets/scenarios/berlin_mission.json" --compare --out "$out/plan"

echo "== plan the low-sun mission (summer evening, 15..45 m, shadows across the direct route)"
# docs/scenarios.md "The low-sun mission": the battery cannot pay for the shortest path through
# the shade; compare_shadows.svg/.png show the shadow each path meets when it gets there.
"$helio" plan "$root/assets/scenarios/berlin_low_sun.json" --compare --out "$out/plan_low_sun"

echo "== fly the Berlin scenario in closed loop (hybrid, reactive, global) through unknown moving obstacles"
"$helio" simulate "$root/assets/scenarios/berlin_dynamic.json" --compare --out "$out/simulate"

echo "== outputs in $out"
ls -l "$out"

echo "== GIS outputs"
# docs/gis.md: GeoTIFFs (GDAL) on a north-up grid of EPSG:25833 for QGIS, and 3D Tiles 1.1
# tilesets (tileset.json + glTF with per-building metadata) for CesiumJS.
"$helio" sunhours "$out/berlin" --date 2026-06-21 --height 30 --out "$out/berlin-sunhours.png" \
  --geotiff "$out/berlin-sunhours.tif"
"$helio" shadow-map "$out/berlin" --time 2026-06-21T16:00:00+02:00 --height 30 \
  --atlas "$out/berlin-2026-06-21.atlas" --out "$out/berlin-shadow-1600.tif"
"$helio" shadow-map "$out/berlin-city" --time 2026-06-21T16:00:00+02:00 --height 30 \
  --atlas "$out/berlin-city-atlas" --resolution 5 --out "$out/berlin-city-shadow-1600.tif"
"$helio" export "$out/berlin" --3dtiles "$out/berlin-3dtiles"
"$helio" export "$out/berlin-city" --3dtiles "$out/berlin-city-3dtiles"
ls -l "$out"/*.tif "$out/berlin-3dtiles" "$out/berlin-city-3dtiles"

# ---- The web viewer (docs/viewer.md) ----------------------------------------------------------
echo "== the web viewer: screenshots of its states into $out/viewer"
# The demo's own Berlin bundle and atlas and the hybrid run's replay, served by
# `helio serve --http 127.0.0.1:0` and driven in Debian's chromium by playwright-core.
replay="$out/simulate/hybrid"
[ -f "$replay/replay.json" ] || replay="$out/simulate"
node "$root/viewer/tests/screenshots.mjs" --helio "$helio" --bundle "$out/berlin" \
  --atlas "$out/berlin-2026-06-21.atlas" --replay "$replay" \
  --viewer "${BUILD_DIR:-$root/build}/viewer/dist" --out "$out/viewer"
echo "== open the viewer: run"
echo "   $helio serve $out/berlin --atlas $out/berlin-2026-06-21.atlas --replay $replay --http 127.0.0.1:8080"
echo "   and open http://127.0.0.1:8080/ in a browser (docs/viewer.md)"
