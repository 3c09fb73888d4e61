# Every plugin lives in plugins/<kind>/<name>/ with its own CMakeLists.txt calling
# efflow_add_plugin(). They are found here, so adding a folder is all it takes.
file(GLOB plugin_dirs LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*/*)
foreach(dir ${plugin_dirs})
  if(EXISTS ${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
