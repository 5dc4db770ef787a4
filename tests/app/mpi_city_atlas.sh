#!/usr/bin/env bash
# `mpirun -np 2 helio atlas CITY` against the single-process run (docs/cluster.md): every unit
# file byte-identical and the same atlas.json apart from cpu_s; then a run killed with SIGKILL
# part-way (every process of it), one unit file deleted and one corrupted, and the run started
# again: it computes exactly the missing and corrupt units and ends with identical files.
# Also: --top and --extent are refused for a city, a unit that fails stops the run with its name, and ranks
# that plan different work stop before any unit.
# Usage: mpi_city_atlas.sh HELIO MPIEXEC ASSETS_DIR WORK_DIR
set -euo pipefail
SECONDS=0
helio=$1 mpiexec=$2 assets=$3 work=$4
# CI runs as root; 2 ranks on 2 cores shared with the rest of the test run.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
mpirun=("$mpiexec" --oversubscribe -np 2)

fail() {
  echo "mpi_city_atlas: FAIL: $*" >&2
  exit 1
}
rm -rf "$work"
mkdir -p "$work"
cd "$work"

# Two Berlin files at 500 m tiles (8 tiles), coarse voxels; 15 hourly slots at 2 m cells in
# units of 2 slots: 64 units, a couple of seconds per run.
berlin=$assets/cities/berlin
"$helio" import "$berlin/tile_3900_5819.gml" "$berlin/tile_3910_5819.gml" --tile-size 500 \
  --resolution 4 --out city >import.log 2>&1 || { cat import.log; fail "import"; }
atlas=(atlas city --start 2024-06-21T04:00Z --end 2024-06-21T18:00Z --step 1h --resolution 2
  --slots-per-unit 2)
units_total=64

# every unit file of $1 and $2 identical (and no file only in one), atlas.json apart from cpu_s
same_atlas() {
  diff -r "$1/tiles" "$2/tiles" >/dev/null || fail "$1 and $2: unit files differ: $(diff -rq "$1/tiles" "$2/tiles" | head -3)"
  diff <(grep -v '"cpu_s"' "$1/atlas.json") <(grep -v '"cpu_s"' "$2/atlas.json") >/dev/null ||
    fail "$1/atlas.json and $2/atlas.json differ apart from cpu_s"
}
unit_files() { find "$1/tiles" -name '*.atlas' ! -name '.*' 2>/dev/null | wc -l; }

"$helio" "${atlas[@]}" --out single >single.out 2>single.err || { cat single.err; fail "single run"; }
grep -q "units       $units_total (computed $units_total, skipped 0)" single.out ||
  fail "single run: $(cat single.out)"
grep -q "ranks       1" single.out || fail "single run did not run as one process"
[ "$(unit_files single)" -eq $units_total ] || fail "single run wrote $(unit_files single) unit files"

# --top and --extent are a single bundle's options
if "$helio" "${atlas[@]}" --top 50 --out refused >refused.out 2>&1; then fail "--top accepted for a city"; fi
grep -q "are for a single bundle" refused.out || fail "--top for a city: $(cat refused.out)"
if "$helio" "${atlas[@]}" --extent 0,0,10,10 --out refused >refused.out 2>&1; then
  fail "--extent accepted for a city"
fi
grep -q "are for a single bundle" refused.out || fail "--extent for a city: $(cat refused.out)"

"${mpirun[@]}" "$helio" "${atlas[@]}" --out mpi >mpi.out 2>mpi.err || { cat mpi.err; fail "mpirun"; }
grep -q "ranks       2" mpi.out || fail "mpirun -np 2: $(cat mpi.out)"
grep -q "computed $units_total, skipped 0" mpi.out || fail "mpirun -np 2: $(cat mpi.out)"
# Progress is on rank 0 only: one 100% line, not one per rank.
[ "$(grep -c 'atlas: 100% ('"$units_total/$units_total"' units' mpi.err)" -eq 1 ] ||
  fail "progress: $(grep 'atlas:' mpi.err | tail -3)"
same_atlas single mpi

# Killed part-way: SIGKILL to mpirun and its ranks once some unit files exist. mpirun runs in a
# session of its own (setsid: its pid is the session id); OpenMPI puts each rank in a process
# group of its own but in that session, so the session's processes are listed and killed.
setsid "${mpirun[@]}" "$helio" "${atlas[@]}" --out killed >killed.out 2>killed.err &
pid=$!
for _ in $(seq 1 3000); do
  [ "$(unit_files killed)" -ge 4 ] && break
  kill -0 $pid 2>/dev/null || break
  sleep 0.01
done
session=$(ps -o pid= -s $pid | tr '\n' ' ')
[ -n "$session" ] && kill -KILL $session 2>/dev/null || true
wait $pid 2>/dev/null || true
for _ in $(seq 1 200); do
  [ -z "$(ps -o pid= -s $pid)" ] && break
  sleep 0.01
done
[ -z "$(ps -o pid= -s $pid)" ] || fail "processes of the killed run still there: $(ps -o pid,comm -s $pid)"
[ -e killed/atlas.json ] && fail "the kill came after the end (atlas.json written); nothing to resume"
existing=$(unit_files killed)
[ "$existing" -ge 4 ] && [ "$existing" -lt $units_total ] ||
  fail "killed run left $existing unit files (want 4 .. $((units_total - 1)))"
mapfile -t files < <(find killed/tiles -name '*.atlas' ! -name '.*' | sort)
rm "${files[0]}"
# one byte in the middle of another flipped (the atlas's SHA-256 no longer matches)
corrupt=${files[1]}
size=$(stat -c %s "$corrupt")
byte=$(od -An -tu1 -j $((size / 2)) -N1 "$corrupt" | tr -d ' ')
printf "$(printf '\\%03o' $(((byte + 1) % 256)))" |
  dd of="$corrupt" bs=1 seek=$((size / 2)) conv=notrunc status=none
cmp -s "$corrupt" "single/${corrupt#killed/}" && fail "corrupting $corrupt changed nothing"

"${mpirun[@]}" "$helio" "${atlas[@]}" --out killed >resumed.out 2>resumed.err ||
  { cat resumed.err; fail "resumed mpirun"; }
kept=$((existing - 2))
grep -q "computed $((units_total - kept)), skipped $kept" resumed.out ||
  fail "resumed run: want computed $((units_total - kept)), skipped $kept; got $(grep units resumed.out)"
same_atlas single killed
# A unit that cannot be built (its tile's mesh.ply removed) fails the run on whichever rank
# had it, after every rank has stopped (no hang): exit status 2, the unit named, no atlas.json.
cp -r city broken_city
broken_tile=$(ls broken_city/tiles | head -1)
rm "broken_city/tiles/$broken_tile/mesh.ply"
status=0
timeout 120 "${mpirun[@]}" "$helio" atlas broken_city --start 2024-06-21T04:00Z \
  --end 2024-06-21T18:00Z --step 1h --resolution 2 --slots-per-unit 15 --out broken \
  >broken.out 2>broken.err || status=$?
[ $status -eq 2 ] || fail "a failing unit: exit status $status, want 2: $(tail -3 broken.err)"
grep -q "unit tiles/$broken_tile/0_15.atlas failed on rank" broken.err ||
  fail "a failing unit is not named: $(grep error broken.err | head -2)"
[ -e broken/atlas.json ] && fail "a run with a failed unit wrote atlas.json"

# Ranks that plan different work (here: rank 1 given another --end, by mpirun's MPMD form)
# stop before any unit, every rank with the error.
status=0
timeout 120 "$mpiexec" --oversubscribe -np 1 "$helio" "${atlas[@]}" --out mixed : \
  -np 1 "$helio" "${atlas[@]/18:00Z/17:00Z}" --out mixed >mixed.out 2>mixed.err || status=$?
[ $status -eq 2 ] || fail "ranks with different plans: exit status $status, want 2"
grep -q "the ranks read different cities or plans" mixed.err ||
  fail "ranks with different plans: $(grep error mixed.err | head -2)"
[ "$(unit_files mixed)" -eq 0 ] || fail "ranks with different plans wrote units"

echo "mpi_city_atlas: ok in ${SECONDS} s (killed with $existing of $units_total units on disk, resumed computing $((units_total - kept)))"
