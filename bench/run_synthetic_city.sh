#!/usr/bin/env bash
# The city-scale measurement of docs/performance.md ("A city: measured and extrapolated"):
# generates the 100 km^2 synthetic city (seed 1), imports its south-west 2 x 2 km (1 km tiles,
# 1 m voxels) and builds the city's one-day atlas (`helio atlas CITY`: work units, per-slot
# halo across tiles, atlas format 2) at 15-minute slots and 1 m, once as one process and once on
# two MPI ranks. Each step runs under /usr/bin/time -v (wall, CPU, peak RSS); bytes on disk
# (du -sb), the units' cpu_s and bytes from atlas.json, and whether the two runs' unit files are
# byte-identical go to stdout.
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

# Summarises an atlas directory's manifest: units, slots, bytes and cpu_s (total, per tile-slot).
summarise_atlas() {
  local dir=$1
  du -sb "$dir" | awk '{print "  on disk (du -sb)", $1, "B"}'
  jq -r '"  slots \(.slots | length) (\(.slots[0].time) .. \(.slots[-1].time)), units \(.units | length), tiles \([.units[].tile] | unique | length)"' "$dir/atlas.json"
  jq -r '[.units[] | .slot_count] | add as $ts
    | "  tile-slots \($ts)"' "$dir/atlas.json"
  jq -r '([.units[].cpu_s] | add) as $c | ([.units[].bytes] | add) as $b
    | ([.units[] | .slot_count] | add) as $ts
    | "  unit cpu_s: sum \($c) s, min \([.units[].cpu_s] | min), max \([.units[].cpu_s] | max); per tile-slot \($c / $ts) s",
      "  unit bytes: sum \($b) B; per tile-slot \($b / $ts) B"' "$dir/atlas.json"
  jq -r '.units | group_by(.tile)[] | "    tile \(.[0].tile): cpu_s \([.[].cpu_s] | add), bytes \([.[].bytes] | add)"' \
    "$dir/atlas.json"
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
  --resolution 1 --out "$work/city"
grep -E "tiles|buildings" "$work/import_2x2km.out" | head -5 || true
du -sb "$work/city" | awk '{print "  city bytes", $1}'
echo "uptime after import: $(uptime)"

atlas_args=(atlas "$work/city" --start "$day_start" --end "$day_end" --step 15m --resolution 1)
measure atlas_1_process "$build/app/helio" "${atlas_args[@]}" --out "$work/atlas1"
summarise_atlas "$work/atlas1"
echo "uptime after 1 process: $(uptime)"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 # The machine runs as root.
measure atlas_2_ranks mpirun --oversubscribe -np 2 "$build/app/helio" "${atlas_args[@]}" \
  --out "$work/atlas2"
summarise_atlas "$work/atlas2"
echo "uptime after 2 ranks: $(uptime)"

# Both runs must write the same unit files, byte for byte.
if (cd "$work/atlas1" && find tiles -type f | sort | xargs sha256sum) >"$work/atlas1.sha256" &&
  (cd "$work/atlas2" && find tiles -type f | sort | xargs sha256sum) >"$work/atlas2.sha256" &&
  cmp -s "$work/atlas1.sha256" "$work/atlas2.sha256"; then
  echo "unit files of the two runs: identical ($(wc -l <"$work/atlas1.sha256") files)"
else
  echo "unit files of the two runs: DIFFERENT"
  exit 1
fi
