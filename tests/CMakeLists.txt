# GoogleTest suite, mirroring core/ and plugins/. Each folder's CMakeLists.txt calls
# efflow_add_test(<name> <sources>) so tests stay small, separate programs.
find_package(GTest REQUIRED)
include(GoogleTest)
set(EFFLOW_TEST_DATA_DIR ${CMAKE_CURRENT_SOURCE_DIR})
function(efflow_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE efflow::core GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    EFFLOW_TEST_DATA_DIR="${EFFLOW_TEST_DATA_DIR}"
    EFFLOW_BUILD_DIR="${CMAKE_BINARY_DIR}"
    EFFLOW_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()
file(GLOB test_dirs LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(dir ${test_dirs})
  if(IS_DIRECTORY ${dir} AND EXISTS ${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
