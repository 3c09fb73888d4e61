# core/base: the floor every layer stands on; no third-party library.
target_sources(efflow_base PRIVATE atomic_file.cc child_process.cc config_node.cc params.cc
               version.cc)
# The commit efflow is built from (version.h). Read when CMake configures; the configure step
# reruns when HEAD or the index moves, so a build of a new commit records it.
find_package(Git QUIET)
set(EFFLOW_GIT_COMMIT unknown)
if(GIT_FOUND AND EXISTS ${CMAKE_SOURCE_DIR}/.git)
  execute_process(COMMAND ${GIT_EXECUTABLE} describe --always --dirty --abbrev=10
                  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR} OUTPUT_VARIABLE EFFLOW_GIT_COMMIT
                  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
               ${CMAKE_SOURCE_DIR}/.git/HEAD ${CMAKE_SOURCE_DIR}/.git/index)
endif()
# On version.cc alone (a new commit recompiles one file), in the scope of core/, where
# efflow_base is made.
set_source_files_properties(version.cc DIRECTORY ${CMAKE_SOURCE_DIR}/core PROPERTIES
                            COMPILE_DEFINITIONS "EFFLOW_GIT_COMMIT=\"${EFFLOW_GIT_COMMIT}\"")
