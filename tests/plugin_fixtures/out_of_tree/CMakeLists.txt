# An out-of-tree plugin, built as its own CMake project against an installed efflow, the way a
# user would: find_package(efflow) provides efflow::core and efflow_add_plugin(). The output
# lands in this project's build folder; point EFFLOW_PLUGIN_PATH there to use it.
cmake_minimum_required(VERSION 3.25)
project(efflow_out_of_tree_plugin LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(efflow REQUIRED)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
efflow_add_plugin(oot_widgets scaler.cc)
efflow_add_plugin(oot_objectives weighted_cfm.cc)
