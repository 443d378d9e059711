cmake_minimum_required(VERSION 3.20)
project(grasplab VERSION 0.1.0 LANGUAGES C CXX)

# grasplab: a remote robot lab server. One folder = one library = one job;
# dependencies point one way: core <- sim, storage <- learning <- server.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

option(GRASPLAB_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(GRASPLAB_BUILD_TESTS "Build the GoogleTest suites" ON)
option(GRASPLAB_BUILD_BENCH "Build the benchmark programs" ON)

add_compile_options(-Wall -Wextra)

# Debug information: line tables only (-g1) in the optimised build and the
# sanitizer builds. Stack traces, ASan reports and profilers keep function
# names with file:line; the compilers spend ~30 % less CPU than with -g
# (measured here: registration.cpp 50.5 -> 34.3 s, ws_connection.cpp 47.9 ->
# 33.6 s, lab_test.cpp 21.3 -> 15.1 s) and the links shrink with it.
# -DGRASPLAB_FULL_DEBUG_INFO=ON for variables and types in gdb.
option(GRASPLAB_FULL_DEBUG_INFO "Full debug information (-g) instead of line tables (-g1)" OFF)
if(NOT GRASPLAB_FULL_DEBUG_INFO)
  add_compile_options($<$<CONFIG:RelWithDebInfo>:-g1>)
  if(GRASPLAB_SANITIZE OR GRASPLAB_TSAN)
    add_compile_options($<$<CONFIG:Debug>:-g1>)
  endif()
endif()

# The linker: mold when the machine has it (deploy/install-deps.sh installs
# Debian's), 4-5x faster than GNU ld on the grasplab executable (5 s against
# 18-26 s here) and the test binaries; GNU ld otherwise.
# -DGRASPLAB_LINKER=default keeps the compiler's default linker.
set(GRASPLAB_LINKER "auto" CACHE STRING "Linker: auto (mold if found), mold, default")
if(NOT GRASPLAB_LINKER STREQUAL "default")
  include(CheckLinkerFlag)
  check_linker_flag(CXX "-fuse-ld=mold" GRASPLAB_HAVE_MOLD)
  if(GRASPLAB_HAVE_MOLD)
    add_link_options(-fuse-ld=mold)
  elseif(GRASPLAB_LINKER STREQUAL "mold")
    message(FATAL_ERROR "GRASPLAB_LINKER=mold but -fuse-ld=mold does not link (apt install mold)")
  endif()
endif()

if(GRASPLAB_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  # A Debug sanitizer build compiles at -O1 (with -g), ASan's recommended
  # setting: at -O0 the Eigen-heavy registration made the learning and
  # trials suites far too slow for CI; -O1 keeps usable stack traces.
  # (Compile options come after CMAKE_CXX_FLAGS_DEBUG on the command line.)
  add_compile_options($<$<CONFIG:Debug>:-O1>)
  add_link_options(-fsanitize=address,undefined)
  # Under ASan, Eigen stops trusting glibc's 16-byte malloc alignment and
  # switches to its own offset allocations, while Debian's PCL binaries free
  # Eigen buffers with plain free(): bad-free. Keep Eigen on plain malloc.
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()
option(GRASPLAB_TSAN "Build with ThreadSanitizer (not together with GRASPLAB_SANITIZE)" OFF)
if(GRASPLAB_TSAN)
  if(GRASPLAB_SANITIZE)
    message(FATAL_ERROR "GRASPLAB_TSAN and GRASPLAB_SANITIZE cannot be combined")
  endif()
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer $<$<CONFIG:Debug>:-O1>)
  add_link_options(-fsanitize=thread)
endif()

include(cmake/dependencies.cmake)

# Modules can be left out of a developer build (they are all on by default
# and in CI); a module is only buildable with everything it depends on.
option(GRASPLAB_WITH_STORAGE "Build storage/" ON)
option(GRASPLAB_WITH_LEARNING "Build learning/ (needs storage)" ON)
option(GRASPLAB_WITH_SERVER "Build server/ (needs everything)" ON)

add_subdirectory(core)
add_subdirectory(sim)
if(GRASPLAB_WITH_STORAGE)
  add_subdirectory(storage)
endif()
if(GRASPLAB_WITH_LEARNING)
  add_subdirectory(learning)
endif()
if(GRASPLAB_WITH_SERVER)
  # live sessions (study rules, protocol, environment workers) before the
  # server that serves them
  if(EXISTS ${PROJECT_SOURCE_DIR}/server/live/CMakeLists.txt)
    add_subdirectory(server/live)
  endif()
  add_subdirectory(server)
  # the live lab (environment workers behind the /ws endpoint), simulator
  # grasp trials for the learning core, scripted participants
  set(GRASPLAB_PARTS "lab;trials;bots" CACHE STRING
      "Which of the wiring parts to build (lab = server/lab, trials, bots)")
  foreach(part ${GRASPLAB_PARTS})
    set(dir ${part})
    if(part STREQUAL "lab")
      set(dir server/lab)
    endif()
    if(EXISTS ${PROJECT_SOURCE_DIR}/${dir}/CMakeLists.txt)
      add_subdirectory(${dir})
    endif()
  endforeach()

  # the `grasplab` command line: the top of the dependency graph (cli/)
  add_subdirectory(cli)
endif()

if(GRASPLAB_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(GRASPLAB_BUILD_BENCH)
  add_subdirectory(bench)
endif()
