# A robot program's build: the runtime's example against an installed efflow, found with
# find_package(efflow COMPONENTS runtime) (tests/runtime/installed_test.sh).
cmake_minimum_required(VERSION 3.20)
project(efflow_runtime_consumer LANGUAGES C CXX)
find_package(efflow REQUIRED COMPONENTS runtime)
add_executable(act_from_recording ${EXAMPLE_SOURCE})
set_target_properties(act_from_recording PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)
target_link_libraries(act_from_recording PRIVATE efflow::runtime)
