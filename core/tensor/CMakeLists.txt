target_sources(efflow_core PRIVATE
  tensor.cc autograd.cc threads.cc child_process.cc atomic_file.cc version.cc
  ops_elementwise.cc ops_reduce.cc ops_shape.cc ops_linalg.cc
  gradcheck.cc)
foreach(optional ops_conv.cc ops_pool.cc ops_norm.cc ops_loss.cc ops_embedding.cc)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${optional})
    target_sources(efflow_core PRIVATE ${optional})
  endif()
endforeach()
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
# efflow_core is made.
set_source_files_properties(version.cc DIRECTORY ${CMAKE_SOURCE_DIR}/core PROPERTIES
                            COMPILE_DEFINITIONS "EFFLOW_GIT_COMMIT=\"${EFFLOW_GIT_COMMIT}\"")
