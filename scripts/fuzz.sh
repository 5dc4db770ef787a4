#!/usr/bin/env bash
# Fuzzes the server's request parser (server/fuzz/fuzz_request.cpp) with clang-14's libFuzzer
# for a bounded time, starting from the seed corpus in tests/fuzz/corpus. Exits non-zero when
# the fuzzer finds a crash, a sanitizer error, a broken reply, a leak or a timeout; the input
# that did it is left in $FUZZ_BUILD_DIR/findings/.
#
#   FUZZ_SECONDS   run time, seconds (default 60)
#   FUZZ_BUILD_DIR separate clang build directory (default <repo>/build-fuzz)
#   JOBS           parallel compile jobs (default 1)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${FUZZ_BUILD_DIR:-$root/build-fuzz}
seconds=${FUZZ_SECONDS:-60}
jobs=${JOBS:-1}
command -v clang++-14 >/dev/null || { echo "fuzz.sh: clang++-14 missing (apt-get install clang-14 libfuzzer-14-dev)" >&2; exit 2; }

if [ ! -f "$build/CMakeCache.txt" ]; then
  # -O1: the layers below only need to run, and compile much faster than at -O2.
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_FLAGS=-O1 -DCMAKE_C_FLAGS=-O1 \
    -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
    -DHELIO_BUILD_FUZZ=ON -DHELIO_BUILD_TESTS=OFF -DHELIO_BUILD_BENCH=OFF
fi
cmake --build "$build" -j"$jobs" --target fuzz_request

# libFuzzer adds what it learns to the first corpus directory: keep the seeds read-only.
work="$build/corpus"
mkdir -p "$work" "$build/findings"
cd "$build/findings"
set +e
"$build/server/fuzz_request" "$work" "$root/tests/fuzz/corpus" \
  -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=4096 \
  -print_final_stats=1 -artifact_prefix="$build/findings/"
rc=$?
set -e
if [ $rc -ne 0 ]; then
  echo "fuzz.sh: the fuzzer failed (exit $rc); reproducer(s):" >&2
  ls -l "$build/findings" >&2
  exit 1
fi
echo "fuzz.sh: no findings in ${seconds} s"
