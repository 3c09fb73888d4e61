# Every plugin lives in plugins/<kind>/<name>/ with its own CMakeLists.txt calling
# efflow_add_plugin() (a task: efflow_add_task(), below). They are found here, so adding a folder
# is all it takes: CONFIGURE_DEPENDS makes a plain `cmake --build build` re-run CMake when a
# plugin's CMakeLists.txt appears or goes away. The files are globbed rather than the folders so
# that a CMakeLists.txt written into a folder that already existed at the last configure counts
# too.

# Every plugin of this tree, for builds of a part (the tests load plugins by name, so
# efflow_unit_tests depends on this).
add_custom_target(efflow_plugins)

# efflow_add_task(NAME SOURCES...): a simulated task's plugin, NAME's register.cc plus SOURCES.
# SOURCES are the object library NAME_code as well, which tests/ links to drive the task
# directly: the task compiles once for its plugin and every test.
function(efflow_add_task name)
  add_library(${name}_code OBJECT ${ARGN})
  target_link_libraries(${name}_code PRIVATE efflow::sim)
  efflow_add_plugin(${name} register.cc LAYER sim)
  target_link_libraries(${name} PRIVATE ${name}_code)
endfunction()

file(GLOB plugin_lists CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/*/CMakeLists.txt)
list(SORT plugin_lists)
# The components of a policy link only up to the policy layer (a deployed policy loads them);
# tasks link the simulator (efflow_add_task, or LAYER sim).
foreach(list_file ${plugin_lists})
  get_filename_component(dir ${list_file} DIRECTORY)
  get_filename_component(kind_dir ${dir} DIRECTORY)
  get_filename_component(kind ${kind_dir} NAME)
  if(kind MATCHES "^(encoders|fields|objectives|samplers)$")
    set(EFFLOW_PLUGIN_LAYER policy)
  else()
    unset(EFFLOW_PLUGIN_LAYER)
  endif()
  add_subdirectory(${dir})
endforeach()
unset(EFFLOW_PLUGIN_LAYER)

# A removed (or renamed) plugin leaves its library in build/plugins/, where efflow would still
# load it; drop every plugin library there that no folder builds any more.
get_property(built_plugins GLOBAL PROPERTY EFFLOW_BUILD_PLUGIN_FILES)
file(GLOB present_plugins ${EFFLOW_BUILD_PLUGIN_DIR}/efflow_plugin_*${CMAKE_SHARED_MODULE_SUFFIX})
foreach(file ${present_plugins})
  get_filename_component(file_name ${file} NAME)
  if(NOT file_name IN_LIST built_plugins)
    message(STATUS "Removing ${file}: no folder under plugins/ builds it any more")
    file(REMOVE ${file})
  endif()
endforeach()
