# efflow: one build for the core library, plugins, the `efflow` command, tests and benchmarks.
cmake_minimum_required(VERSION 3.25)
project(efflow VERSION 0.1.0 LANGUAGES C CXX)

option(EFFLOW_BUILD_TESTS "Build the GoogleTest suite" ON)
option(EFFLOW_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
# libFuzzer targets of tests/fuzz (clang only; scripts/fuzz.sh builds them in build-fuzz/).
option(EFFLOW_FUZZ "Build the libFuzzer targets of tests/fuzz (clang)" OFF)
# Sanitizers for every target, e.g. -DEFFLOW_SANITIZE=address,undefined: scripts/test-sanitize.sh
# builds the suite so in build-sanitize/ and runs it. Any report stops the program (no recovery).
set(EFFLOW_SANITIZE "" CACHE STRING "Sanitizers for every target (e.g. address,undefined)")
# -march=native by default because efflow is built where it runs; set e.g. x86-64-v3 for a
# binary that must run on other machines.
set(EFFLOW_ARCH "native" CACHE STRING "Value passed to -march (native, x86-64-v3, ...)")

# ccache, when installed, for every compile (-DEFFLOW_CCACHE=OFF leaves it out). Paths are
# hashed relative to the source tree and without the build folder, so a fresh clone or another
# build tree of this machine compiles unchanged sources from the cache.
option(EFFLOW_CCACHE "Compile through ccache when it is installed" ON)
if(EFFLOW_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  find_program(EFFLOW_CCACHE_PROGRAM ccache)
  if(EFFLOW_CCACHE_PROGRAM)
    set(launcher ${CMAKE_COMMAND} -E env CCACHE_BASEDIR=${CMAKE_SOURCE_DIR} CCACHE_NOHASHDIR=1
                 ${EFFLOW_CCACHE_PROGRAM})
    set(CMAKE_C_COMPILER_LAUNCHER ${launcher})
    set(CMAKE_CXX_COMPILER_LAUNCHER ${launcher})
  endif()
endif()

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_CXX_VISIBILITY_PRESET hidden)
set(CMAKE_VISIBILITY_INLINES_HIDDEN ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
add_compile_options(-Wall -Wextra -Wno-unused-parameter -march=${EFFLOW_ARCH})
# GCC 12 reports false positives inside its own AVX-512 intrinsics when Eigen uses them.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_compile_options(-Wno-maybe-uninitialized)
endif()
if(EFFLOW_SANITIZE)
  add_compile_options(-fsanitize=${EFFLOW_SANITIZE} -fno-sanitize-recover=all
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${EFFLOW_SANITIZE})
endif()

include(GNUInstallDirs)
# The installed `efflow` finds the core libraries beside it without LD_LIBRARY_PATH. After
# GNUInstallDirs: before it CMAKE_INSTALL_LIBDIR is empty on a fresh configure.
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
include(GenerateExportHeader)
include(cmake/efflow_plugin.cmake)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Bullet MODULE REQUIRED)
find_package(Ceres REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio)
find_package(yaml-cpp REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C CXX)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)

# Headers are included as <efflow/<folder>/<file>.h>; in the build tree that prefix is a link to
# core/, in the install tree it is include/efflow/.
set(EFFLOW_GENERATED_INCLUDE ${CMAKE_BINARY_DIR}/include)
file(MAKE_DIRECTORY ${EFFLOW_GENERATED_INCLUDE})
file(CREATE_LINK ${CMAKE_SOURCE_DIR}/core ${EFFLOW_GENERATED_INCLUDE}/efflow SYMBOLIC)

# Plugins are written here so the executable finds them in the build tree without any setting.
set(EFFLOW_BUILD_PLUGIN_DIR ${CMAKE_BINARY_DIR}/plugins)
set(EFFLOW_INSTALL_PLUGIN_DIR ${CMAKE_INSTALL_LIBDIR}/efflow/plugins)
# The shipped configs/ go here; an installed efflow looks up `defaults:` entries in it
# (core/config/CMakeLists.txt).
set(EFFLOW_INSTALL_CONFIG_DIR ${CMAKE_INSTALL_DATADIR}/efflow/configs)

add_subdirectory(core)
add_subdirectory(plugins)
add_subdirectory(apps)

if(EFFLOW_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(EFFLOW_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
# With the test suite on, tests/CMakeLists.txt adds tests/fuzz like every tests/ folder.
if(EFFLOW_FUZZ AND NOT EFFLOW_BUILD_TESTS)
  add_subdirectory(tests/fuzz)
endif()

# --- install + package config so out-of-tree plugins can find_package(efflow) ---
include(CMakePackageConfigHelpers)
get_property(efflow_layers GLOBAL PROPERTY EFFLOW_LAYERS)
install(TARGETS ${efflow_layers} efflow_core efflow_runtime EXPORT efflowTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY core/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/efflow
        FILES_MATCHING PATTERN "*.h")
install(FILES ${EFFLOW_GENERATED_INCLUDE}/efflow_export.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY configs/ DESTINATION ${EFFLOW_INSTALL_CONFIG_DIR})
install(FILES cmake/efflow_plugin.cmake DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/efflow)
install(EXPORT efflowTargets NAMESPACE efflow:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/efflow)
configure_package_config_file(cmake/efflow-config.cmake.in
  ${CMAKE_BINARY_DIR}/efflow-config.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/efflow
  PATH_VARS EFFLOW_INSTALL_PLUGIN_DIR EFFLOW_INSTALL_CONFIG_DIR)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/efflow-config-version.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/efflow-config.cmake ${CMAKE_BINARY_DIR}/efflow-config-version.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/efflow)
