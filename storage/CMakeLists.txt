# storage: the database (schema, migrations, typed repositories, exports).
add_library(grasplab_storage STATIC
  src/placeholder.cpp
)
target_include_directories(grasplab_storage PUBLIC include)
target_link_libraries(grasplab_storage
  PUBLIC grasplab_core
  PRIVATE PkgConfig::SQLITE3 nlohmann_json::nlohmann_json Threads::Threads)
