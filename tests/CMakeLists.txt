# Test suites mirror the source folders. Each suite is one GoogleTest binary
# per module, registered with CTest through gtest_discover_tests.
function(grasplab_add_test name)
  # SERIAL: the suite's tests never run beside other tests (ctest -j), for
  # suites that compare frame rates within one run.
  cmake_parse_arguments(T "SERIAL" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main Threads::Threads)
  target_compile_definitions(${name} PRIVATE
    GRASPLAB_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    GRASPLAB_BINARY_DIR="${PROJECT_BINARY_DIR}")
  # Test names in CTest are "<suite>.<Case>.<Test>" where <suite> is the
  # binary's name without "_tests" (core, sim, sim_perception, storage ...).
  string(REGEX REPLACE "_tests$" "" suite ${name})
  if(T_SERIAL)
    gtest_discover_tests(${name} TEST_PREFIX "${suite}." DISCOVERY_TIMEOUT 60
      PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE)
  else()
    gtest_discover_tests(${name} TEST_PREFIX "${suite}." DISCOVERY_TIMEOUT 60
      PROPERTIES TIMEOUT 600)
  endif()
endfunction()

# libpng for tests that write textures and read previews (trials, lab)
pkg_check_modules(TESTS_PNG REQUIRED IMPORTED_TARGET GLOBAL libpng)

add_subdirectory(core)
add_subdirectory(sim)
if(GRASPLAB_WITH_STORAGE)
  add_subdirectory(storage)
endif()
if(GRASPLAB_WITH_LEARNING)
  add_subdirectory(learning)
endif()
if(GRASPLAB_WITH_SERVER)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/live/CMakeLists.txt)
    add_subdirectory(live)
  endif()
  # the server suite talks HTTP through the bots' client (bots/)
  if(TARGET grasplab_http_client)
    add_subdirectory(server)
  endif()
endif()
if(GRASPLAB_WITH_SERVER)
  foreach(dir ${GRASPLAB_PARTS})
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
      add_subdirectory(${dir})
    endif()
  endforeach()
endif()

# deployment files: the systemd unit of a lab node (nginx's configuration is
# tested with a real nginx and browser in tests/web/nginx.test.mjs)
if(TARGET grasplab)
  add_test(NAME deploy.SystemdUnitVerifies
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/deploy/systemd_unit_test.sh ${PROJECT_SOURCE_DIR}
                   $<TARGET_FILE:grasplab>)
  set_tests_properties(deploy.SystemdUnitVerifies PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 60)
endif()
