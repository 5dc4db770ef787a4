#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test; then the unit tests again under
# AddressSanitizer + UndefinedBehaviorSanitizer, then fuzzes the server's request parser for a
# bounded time (scripts/fuzz.sh). Prints the failing tests' output.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/install-deps.sh"

run_suite() {
  local build_dir=$1
  local label=$2
  shift 2
  if ! (cd "$build_dir" && ctest --output-on-failure --timeout 600 -j 2 "$@" ${CTEST_ARGS:-}); then
    echo "test.sh: $label tests failed" >&2
    return 1
  fi
}

status=0
echo "== release build"
# Benchmarks are not needed to test (scripts/demo.sh builds them); leaving them out keeps the
# whole run under 30 minutes on the 2-core machine.
BUILD_DIR=$root/build "$root/scripts/build.sh" -DHELIO_BUILD_BENCH=OFF
run_suite "$root/build" release || status=1

if [ "${HELIO_SKIP_SANITIZERS:-0}" != 1 ]; then
  echo "== AddressSanitizer + UndefinedBehaviorSanitizer build (clang-14) of the unit tests and the fuzz target"
  # clang, so that the libFuzzer target of the request parser comes from the same build;
  # -O1 without debug info: CGAL-heavy sources compile much faster, sanitizers still see all.
  BUILD_DIR=$root/build-asan BUILD_TYPE=None "$root/scripts/build.sh" \
    -DHELIO_SANITIZE=ON -DHELIO_BUILD_BENCH=OFF -DHELIO_BUILD_FUZZ=ON \
    -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
    -DCMAKE_CXX_FLAGS=-O1 -DCMAKE_C_FLAGS=-O1
  # The packaging test (find_package(helio) from an installed tree) ran in the release stage;
  # it checks CMake files, not code the sanitizers could see, so it is left out here. So are the
  # browser (viewer/) and Python client (python/) suites: they test the page and the client
  # against the release `helio`, and their C++ side (the HTTP bridge, the server) is in the
  # unit tests that do run here.
  # tests/lsan.supp: fontconfig's caches (cairo text in the plots) live until exit by design.
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=0 UBSAN_OPTIONS=print_stacktrace=1 \
    LSAN_OPTIONS=suppressions=$root/tests/lsan.supp \
    run_suite "$root/build-asan" sanitizer -LE "consumer|browser|python" || status=1
  if [ "${HELIO_SKIP_FUZZ:-0}" != 1 ]; then
    echo "== libFuzzer on the server (request parser, line framing) (bounded time, corpora in tests/fuzz/)"
    FUZZ_BUILD_DIR=$root/build-asan FUZZ_SECONDS=${FUZZ_SECONDS:-45} "$root/scripts/fuzz.sh" || status=1
  fi
fi
exit $status
