# cli: the `grasplab` command line (one executable, subcommands), the top of
# the dependency graph: it wires the server, the live lab, the simulator, the
# learning core, the trials and the bots together, and nothing below it
# includes it. The subcommands of a part come with the part: `learn` and
# `objects` with trials, `bot`/`crowd`/`loadtest` with bots, the live lab
# behind `serve` with server/lab; main.cpp sees which parts are built through
# GRASPLAB_WITH_LAB / _TRIALS / _BOTS.

# `learn` and `objects` as libraries: the trials and object-library suites
# test them without the binary, and they are compiled once for both.
if(TARGET grasplab_trials)
  add_library(grasplab_cli_learn STATIC src/cli_learn.cpp src/cli_learn_data.cpp)
  target_include_directories(grasplab_cli_learn PUBLIC src)
  target_link_libraries(grasplab_cli_learn
    PUBLIC grasplab_trials grasplab_learning grasplab_storage grasplab_sim
    PRIVATE nlohmann_json::nlohmann_json)
  target_compile_options(grasplab_cli_learn PRIVATE -Wall -Wextra)

  add_library(grasplab_cli_objects STATIC src/cli_objects.cpp)
  target_include_directories(grasplab_cli_objects PUBLIC src)
  target_link_libraries(grasplab_cli_objects
    PUBLIC grasplab_trials grasplab_storage
    PRIVATE nlohmann_json::nlohmann_json)
  target_compile_options(grasplab_cli_objects PRIVATE -Wall -Wextra)
endif()

# build/server/grasplab, where the scripts, the docs and the web tests look
add_executable(grasplab src/main.cpp src/cli_sim.cpp src/cli_serve.cpp)
set_target_properties(grasplab PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/server)
target_include_directories(grasplab PRIVATE src)
target_link_libraries(grasplab PRIVATE grasplab_server grasplab_storage grasplab_sim
                                       grasplab_learning nlohmann_json::nlohmann_json)
target_compile_options(grasplab PRIVATE -Wall -Wextra)
foreach(part lab trials bots)
  if(TARGET grasplab_${part})
    target_link_libraries(grasplab PRIVATE grasplab_${part})
    string(TOUPPER ${part} part_upper)
    target_compile_definitions(grasplab PRIVATE GRASPLAB_WITH_${part_upper}=1)
  endif()
endforeach()
if(TARGET grasplab_trials)
  target_link_libraries(grasplab PRIVATE grasplab_cli_learn grasplab_cli_objects)
endif()
if(TARGET grasplab_bots)
  target_sources(grasplab PRIVATE src/cli_bot.cpp)
endif()
