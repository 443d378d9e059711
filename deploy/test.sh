#!/usr/bin/env bash
# The whole test suite on a fresh machine: installs what is missing, builds
# (normal and sanitizer builds), runs every test. Exit code 0 = all passed.
#   deploy/test.sh            everything
#   GRASPLAB_SKIP_SANITIZE=1  skip the ASan+UBSan build
#   GRASPLAB_SKIP_TSAN=1      skip the ThreadSanitizer build of the live, lab,
#                             storage and hashing concurrency tests
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
jobs=${GRASPLAB_JOBS:-$(nproc)}

deploy/install-deps.sh

echo "== build (RelWithDebInfo) =="
start=$SECONDS
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build build -j "$jobs"
echo "build: $((SECONDS - start)) s"

echo "== tests =="
start=$SECONDS
(cd build && ctest --output-on-failure -j "$jobs" --timeout 900)
echo "tests: $((SECONDS - start)) s"

echo "== web pages: build, unit tests, browser tests (headless Chromium) =="
start=$SECONDS
tests/web/run.sh build/server/grasplab
echo "web tests: $((SECONDS - start)) s"

if [[ -z "${GRASPLAB_SKIP_SANITIZE:-}" ]]; then
  echo "== sanitizer build (ASan + UBSan): every suite =="
  # Debug + GRASPLAB_SANITIZE compiles at -O1 -g1 (CMakeLists.txt): ASan's
  # recommended setting (at -O0 single trials tests took 90-570 s).
  cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=Debug -DGRASPLAB_SANITIZE=ON \
    -DGRASPLAB_BUILD_BENCH=OFF >/dev/null
  # every suite: the threaded code (live workers and sessions, the live
  # lab, the HTTP server) and the parsers of untrusted input (protocol,
  # HTTP, archives, recordings) included
  asan_targets=(core_tests core_pcd_tests sim_tests sim_perception_tests storage_tests lab_tests
    learning_tests trials_tests live_tests server_tests bots_tests)
  asan_suites='core|core_pcd|sim|sim_perception|storage|lab|learning|trials|live|server|bots'
  start=$SECONDS
  cmake --build build-asan -j "$jobs" --target "${asan_targets[@]}"
  echo "asan build: $((SECONDS - start)) s"
  export ASAN_OPTIONS=detect_leaks=0:abort_on_error=1
  # the trials suite's one run of the real binary takes the normal build's
  export GRASPLAB_BIN=$root/build/server/grasplab
  export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
  # the frame-rate comparison and the flood timing of the live lab mean
  # nothing in a sanitizer build (the workers run several times slower);
  # the crowd run's throughput comparison neither. The trials suite's
  # learning runs and CLI runs repeat, on simulated data, the learning code
  # the learning suite runs under ASan (8x slower here, 10 minutes of CI):
  # the untrusted-input cases of trials (imported recordings) stay
  start=$SECONDS
  (cd build-asan && ctest --output-on-failure -j "$jobs" --timeout 1800 \
    -R "^(${asan_suites})\\." \
    -E 'AClientThatNeverReads|BadInputIsAnswered|Crowd\.|trials\.(LearningRuns|CliLearn)\.')
  echo "asan tests: $((SECONDS - start)) s"
fi

if [[ -z "${GRASPLAB_SKIP_TSAN:-}" ]]; then
  echo "== ThreadSanitizer build: live, lab and storage concurrency tests =="
  # set before the build: test discovery runs the binaries, and at exit
  # OpenNI 2 (through PCL) trips TSan; tests/tsan.supp names only libraries
  # that are not instrumented (Mesa's llvmpipe threads, OpenNI 2)
  export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$root/tests/tsan.supp"
  cmake -S . -B build-tsan -G Ninja -DCMAKE_BUILD_TYPE=Debug -DGRASPLAB_TSAN=ON \
    -DGRASPLAB_BUILD_BENCH=OFF >/dev/null
  start=$SECONDS
  cmake --build build-tsan -j "$jobs" --target live_tests lab_tests storage_tests server_tests
  echo "tsan build: $((SECONDS - start)) s"
  start=$SECONDS
  # the threaded parts: environment workers and sessions, the live lab,
  # DbWriter and concurrent stores, the hashing pool and login limiter
  (cd build-tsan && ctest --output-on-failure -j "$jobs" --timeout 1800 \
    -R '^(live\.(EnvironmentWorker|Session)|lab\.|storage\.(Concurrency|DbWriter)|server\.PasswordHashing)' \
    -E 'AClientThatNeverReads|BadInputIsAnswered')
  echo "tsan tests: $((SECONDS - start)) s"
fi
echo "== all tests passed in $SECONDS s =="
