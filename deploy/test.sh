#!/usr/bin/env bash
# The whole test suite on a fresh machine: installs what is missing, builds
# (normal and sanitizer builds), runs every test. Exit code 0 = all passed.
#   deploy/test.sh            everything
#   GRASPLAB_SKIP_SANITIZE=1  skip the ASan+UBSan build
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
jobs=${GRASPLAB_JOBS:-$(nproc)}

deploy/install-deps.sh

echo "== build (RelWithDebInfo) =="
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build build -j "$jobs"

echo "== tests =="
(cd build && ctest --output-on-failure -j "$jobs" --timeout 900)

echo "== web pages: build, unit tests, browser tests (headless Chromium) =="
tests/web/run.sh build/server/grasplab

if [[ -z "${GRASPLAB_SKIP_SANITIZE:-}" ]]; then
  echo "== sanitizer build (ASan + UBSan): core, sim, perception, storage, live-lab, learning and trials tests =="
  # Debug + GRASPLAB_SANITIZE compiles at -O1 -g (CMakeLists.txt): ASan's
  # recommended setting (at -O0 single trials tests took 90-570 s).
  cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=Debug -DGRASPLAB_SANITIZE=ON \
    -DGRASPLAB_BUILD_BENCH=OFF >/dev/null
  cmake --build build-asan -j "$jobs" --target core_tests core_pcd_tests sim_tests \
    sim_perception_tests storage_tests lab_tests learning_tests trials_tests
  export ASAN_OPTIONS=detect_leaks=0:abort_on_error=1
  export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
  # the frame-rate comparison and the flood timing of the live lab mean
  # nothing in a sanitizer build (the workers run several times slower)
  (cd build-asan && ctest --output-on-failure -j "$jobs" --timeout 1800 \
    -R '^(core|core_pcd|sim|sim_perception|storage|lab|learning|trials)\.' \
    -E 'AClientThatNeverReads|BadInputIsAnswered')
fi
echo "== all tests passed =="
