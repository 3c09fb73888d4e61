# GoogleTest suite, mirroring core/ and plugins/. Each folder's CMakeLists.txt calls
# efflow_add_test(<name> <sources> [LABELS <label>...]) so tests stay small, separate programs.
#
# Every test carries CTest labels (`ctest -L unit`, `ctest -LE slow`):
#   unit     in-process tests of the libraries, fuzz corpus replays; the sanitizer suite runs
#            these (scripts/test-sanitize.sh builds only them: the target efflow_unit_tests)
#   process  drive the efflow binary (or an install) as a user would; Release only
#   slow     take more than about 10 s on their own (the developer's quick loop skips them)
#   speed    bound a speed, so they only mean something in an optimised build; Release only
# A program without LABELS is a unit test.
find_package(GTest REQUIRED)
include(GoogleTest)
set(EFFLOW_TEST_DATA_DIR ${CMAKE_CURRENT_SOURCE_DIR})
# Tests load plugins by name (the shipped configs name every one), so all of them come along.
add_custom_target(efflow_unit_tests)
add_dependencies(efflow_unit_tests efflow_plugins)

# efflow_add_test(name sources... [LABELS label...] [PROPERTIES prop value...])
function(efflow_add_test name)
  cmake_parse_arguments(PARSE_ARGV 1 arg "" "" "LABELS;PROPERTIES")
  add_executable(${name} ${arg_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE efflow::core GTest::gtest GTest::gtest_main)
  # -O1 in Release: a test's own code (assertions, fixtures, reference loops) is not what is
  # measured, the libraries and plugins it calls stay at -O3, and -O1 compiles the test
  # programs in about two thirds of the time (CI builds them on every run).
  target_compile_options(${name} PRIVATE $<$<CONFIG:Release>:-O1>)
  target_compile_definitions(${name} PRIVATE
    EFFLOW_TEST_DATA_DIR="${EFFLOW_TEST_DATA_DIR}"
    EFFLOW_BUILD_DIR="${CMAKE_BINARY_DIR}"
    EFFLOW_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  set(labels ${arg_LABELS})
  if(NOT labels)
    set(labels unit)
  endif()
  if(unit IN_LIST labels)
    add_dependencies(efflow_unit_tests ${name})
  endif()
  # Listed when ctest runs, not after every link: building a tree runs none of its programs
  # (under the sanitizers that alone took minutes), and a program left unbuilt is not listed.
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60 TEST_LIST ${name}_TESTS
                       PROPERTIES TIMEOUT 600 ${arg_PROPERTIES})
  # Labels are set by a script ctest reads after the listing: gtest_discover_tests' PROPERTIES
  # keep only the first element of a list value.
  set(label_script ${CMAKE_CURRENT_BINARY_DIR}/${name}_labels.cmake)
  file(WRITE ${label_script}
       "if(${name}_TESTS)\n  set_tests_properties(\${${name}_TESTS} PROPERTIES LABELS \"${labels}\")\nendif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${label_script})
endfunction()

# efflow_label_test(test [TARGET program] LABELS label...): labels a test added with add_test()
# (a script, an example program); a unit test's program joins efflow_unit_tests.
function(efflow_label_test test)
  cmake_parse_arguments(PARSE_ARGV 1 arg "" "TARGET" "LABELS")
  set_property(TEST ${test} PROPERTY LABELS ${arg_LABELS})
  if(arg_TARGET AND unit IN_LIST arg_LABELS)
    add_dependencies(efflow_unit_tests ${arg_TARGET})
  endif()
endfunction()

file(GLOB test_dirs LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(dir ${test_dirs})
  if(IS_DIRECTORY ${dir} AND EXISTS ${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
