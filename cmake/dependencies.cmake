# Third-party dependencies, all from Debian 12 packages (deploy/install-deps.sh).
# Each is wrapped in an imported target so module CMake files only name targets.
find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)

# Bullet: rigid-body physics of the lab.
pkg_check_modules(BULLET REQUIRED IMPORTED_TARGET bullet)
# OSMesa: off-screen OpenGL rendering of the cameras without a display.
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)
# libjpeg-turbo (TurboJPEG API): camera frame encoding.
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET libturbojpeg)
# assimp: mesh import (OBJ/PLY/STL/Collada).
pkg_check_modules(ASSIMP REQUIRED IMPORTED_TARGET assimp)
# SQLite: the embedded database.
pkg_check_modules(SQLITE3 REQUIRED IMPORTED_TARGET sqlite3)
# libpq: the PostgreSQL client library (the second storage backend).
pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET libpq)
# libsodium: argon2id password hashing and a CSPRNG for tokens.
pkg_check_modules(SODIUM REQUIRED IMPORTED_TARGET libsodium)
# OpenSSL: optional built-in TLS.
find_package(OpenSSL REQUIRED)
# nlohmann-json: JSON messages and documents.
find_package(nlohmann_json 3.10 REQUIRED)
# Boost (Asio/Beast header-only, compiled once in server/src/asio_impl.cpp).
find_package(Boost 1.74 REQUIRED)

# PCL: find_package(PCL) fails on Debian 12 (its VTK wants MPI::MPI_C), the
# pkg-config files work. Only the components we use.
pkg_check_modules(PCL REQUIRED IMPORTED_TARGET
  pcl_common pcl_kdtree pcl_search pcl_filters
  pcl_sample_consensus pcl_segmentation pcl_features
  pcl_keypoints pcl_registration pcl_io)
add_library(grasplab_pcl INTERFACE)
target_link_libraries(grasplab_pcl INTERFACE PkgConfig::PCL Eigen3::Eigen)
# PCL's pkg-config Cflags pull in -I for VTK etc.; silence warnings from its headers.
target_compile_options(grasplab_pcl INTERFACE -Wno-deprecated-declarations)

if(GRASPLAB_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()
