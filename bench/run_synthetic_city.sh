#!/usr/bin/env bash
# The city-scale measurement of docs/performance.md ("A city: measured and extrapolated"):
# generates the 100 km^2 synthetic city (seed 1), imports its south-west 2 x 2 km (1 km tiles,
# 1 m voxels) and builds each tile's one-day atlas at 15-minute slots and 1 m with today's
# per-tile path (`helio atlas TILE --extent` over the tile's square, no cross-tile halo).
# Each step runs under /usr/bin/time -v (wall, CPU, peak RSS); a summary goes to stdout.
#
#   bash bench/run_synthetic_city.sh [BUILD_DIR] [WORK_DIR]
set -euo pipefail
build=${1:-build}
work=${2:-/tmp/helio_synthetic_city}
day_start=2026-06-21T00:00Z   # The longest day: the most daylight slots, the worst case.
day_end=2026-06-21T23:59Z
rm -rf "$work"
mkdir -p "$work"

# Runs a step under /usr/bin/time -v, prints "name wall_s user_s sys_s peak_MiB".
measure() {
  local name=$1
  shift
  /usr/bin/time -v "$@" >"$work/$name.out" 2>"$work/$name.time"
  awk -v name="$name" '
    /Elapsed \(wall clock\)/ { n = split($NF, t, ":"); wall = (n == 3) ? t[1]*3600 + t[2]*60 + t[3] : t[1]*60 + t[2] }
    /User time/ { user = $NF } /System time/ { sys = $NF }
    /Maximum resident/ { rss = $NF / 1024 }
    END { printf "%-28s wall %8.2f s  user %8.2f s  sys %6.2f s  peak %7.0f MiB\n", name, wall, user, sys, rss }' \
    "$work/$name.time"
}

echo "machine: $(nproc) cores, $(awk '/MemTotal/ {printf "%.0f GiB", $2/1048576}' /proc/meminfo); $(uptime)"
measure generate_100km2 "$build/bench/helio_synthetic_city" --seed 1 --size 10000 \
  --out "$work/city100.city.json"
cat "$work/generate_100km2.out"
ls -l "$work/city100.city.json" | awk '{print "  file bytes", $5}'
measure generate_part "$build/bench/helio_synthetic_city" --seed 1 --size 10000 \
  --part 0,0,2000,2000 --out "$work/part.city.json"
cat "$work/generate_part.out"
measure import_2x2km "$build/app/helio" import "$work/part.city.json" --tile-size 1000 \
  --out "$work/city"
grep -E "tiles|buildings" "$work/import_2x2km.out" | head -5 || true
du -sb "$work/city" | awk '{print "  city bytes", $1}'
echo "uptime after import: $(uptime)"

# The four tiles owning the part's buildings (the part's own 1 km squares).
for id in 400000_5810000 401000_5810000 400000_5811000 401000_5811000; do
  measure "atlas_$id" "$build/app/helio" atlas "$work/city/tiles/$id" --start "$day_start" \
    --end "$day_end" --step 15m --resolution 1 --extent=-500,-500,500,500 \
    --out "$work/atlas_$id.atlas"
  grep -E "slots|grid|ranges" "$work/atlas_$id.out" | sed 's/^/  /'
  ls -l "$work/atlas_$id.atlas" | awk '{print "  atlas bytes", $5}'
  echo "  uptime: $(uptime)"
done
