# libefflow_core: the only library plugins link against. Each folder adds its own sources
# (core/<folder>/CMakeLists.txt) so that the folders stay independent units.
add_library(efflow_core SHARED)
add_library(efflow::core ALIAS efflow_core)
set_target_properties(efflow_core PROPERTIES OUTPUT_NAME efflow_core EXPORT_NAME core)
generate_export_header(efflow_core BASE_NAME EFFLOW
                       EXPORT_FILE_NAME ${EFFLOW_GENERATED_INCLUDE}/efflow_export.h)
target_include_directories(efflow_core PUBLIC
  $<BUILD_INTERFACE:${EFFLOW_GENERATED_INCLUDE}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_definitions(efflow_core PRIVATE
  EFFLOW_BUILD_PLUGIN_DIR="${EFFLOW_BUILD_PLUGIN_DIR}"
  EFFLOW_INSTALL_PLUGIN_DIR="${CMAKE_INSTALL_PREFIX}/${EFFLOW_INSTALL_PLUGIN_DIR}")
target_link_libraries(efflow_core
  PUBLIC Eigen3::Eigen
  PRIVATE ${CMAKE_DL_LIBS} Threads::Threads)

foreach(folder tensor nn equi policy registry config data sim runtime train)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/CMakeLists.txt)
    add_subdirectory(${folder})
  endif()
endforeach()
