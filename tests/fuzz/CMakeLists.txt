# libFuzzer targets for efflow's parsers of untrusted input (tests/fuzz/README.md). Added by
# -DEFFLOW_FUZZ=ON with clang only; build the core libraries instrumented too, e.g.
#   CMAKE_CXX_FLAGS="-fsanitize=address,undefined,fuzzer-no-link -fno-sanitize-recover=undefined"
# (scripts/fuzz.sh configures build-fuzz/ that way).
set(EFFLOW_FUZZ_TARGETS config override robomimic checkpoint bundle sweep manifest metrics eval_json)

# In every build with tests: each target's seeds replayed once through a plain main()
# (replay_main.cc), a unit test, so the sanitizer suite runs them too.
if(EFFLOW_BUILD_TESTS)
  foreach(name ${EFFLOW_FUZZ_TARGETS})
    add_executable(fuzz_${name}_replay fuzz_${name}.cc replay_main.cc)
    target_link_libraries(fuzz_${name}_replay PRIVATE efflow::core)
    # fuzz_sweep links the shipped configs/ folders beside its sweep file.
    target_compile_definitions(fuzz_${name}_replay PRIVATE EFFLOW_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
    add_test(NAME fuzz_replay_${name}
             COMMAND fuzz_${name}_replay ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    set_tests_properties(fuzz_replay_${name} PROPERTIES TIMEOUT 300)
    efflow_label_test(fuzz_replay_${name} TARGET fuzz_${name}_replay LABELS unit)
  endforeach()
endif()

if(NOT EFFLOW_FUZZ)
  return()
endif()
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(WARNING "EFFLOW_FUZZ needs clang (libFuzzer); ${CMAKE_CXX_COMPILER_ID} found: "
                  "no fuzz targets are added")
  return()
endif()

set(EFFLOW_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
add_custom_target(efflow_fuzz)
foreach(name ${EFFLOW_FUZZ_TARGETS})
  add_executable(fuzz_${name} fuzz_${name}.cc)
  target_link_libraries(fuzz_${name} PRIVATE efflow::core)
  target_compile_definitions(fuzz_${name} PRIVATE EFFLOW_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  target_compile_options(fuzz_${name} PRIVATE ${EFFLOW_FUZZ_FLAGS})
  target_link_options(fuzz_${name} PRIVATE ${EFFLOW_FUZZ_FLAGS})
  add_dependencies(efflow_fuzz fuzz_${name})
endforeach()
