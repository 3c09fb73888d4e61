# The runtime: a fixture made by the real commands (collect, train, export with a recording),
# the bundle reader and the C API (runtime_test), and the C and Python examples acting from the
# recording exactly as the runtime did.
set(fixture ${CMAKE_CURRENT_BINARY_DIR}/fixture)
# The fixture is data (a run folder and its bundle), read the same whichever build wrote it: by
# default this tree's efflow writes it; EFFLOW_FIXTURE_EFFLOW names another build's binary
# instead, so a tree that runs only the unit tests need not build the application
# (scripts/test-sanitize.sh passes the Release tree's).
set(EFFLOW_FIXTURE_EFFLOW "" CACHE FILEPATH
    "efflow binary that makes the runtime tests' fixture (empty: this tree's)")
if(EFFLOW_FIXTURE_EFFLOW)
  set(fixture_efflow ${EFFLOW_FIXTURE_EFFLOW})
else()
  set(fixture_efflow $<TARGET_FILE:efflow>)
endif()
add_test(NAME runtime_fixture
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/make_fixture.sh ${fixture_efflow}
                 ${CMAKE_SOURCE_DIR} ${fixture})
set_tests_properties(runtime_fixture PROPERTIES FIXTURES_SETUP runtime_bundle TIMEOUT 600)
efflow_label_test(runtime_fixture LABELS process)

# A unit test of the bundle reader and the C API, on the fixture (which ctest makes first even
# when only unit tests are asked for): the fixture's program, when it is this tree's, joins
# efflow_unit_tests (every plugin is there already).
efflow_add_test(runtime_test runtime_test.cc PROPERTIES FIXTURES_REQUIRED runtime_bundle)
target_link_libraries(runtime_test PRIVATE efflow::runtime nlohmann_json::nlohmann_json)
target_compile_definitions(runtime_test PRIVATE EFFLOW_RUNTIME_FIXTURE="${fixture}")
if(NOT EFFLOW_FIXTURE_EFFLOW)
  add_dependencies(efflow_unit_tests efflow)
endif()

# The C example links the runtime alone, as a robot's program would.
add_executable(runtime_c_example ${CMAKE_SOURCE_DIR}/core/runtime/examples/act_from_recording.c)
set_target_properties(runtime_c_example PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)
target_link_libraries(runtime_c_example PRIVATE efflow::runtime)
add_test(NAME runtime_c_example
         COMMAND bash -c "$<TARGET_FILE:runtime_c_example> ${fixture}/policy.efpb ${fixture}/recording.txt > ${fixture}/c_actions.txt && cmp ${fixture}/c_actions.txt ${fixture}/recording.txt.actions")
set_tests_properties(runtime_c_example PROPERTIES FIXTURES_REQUIRED runtime_bundle TIMEOUT 120)
efflow_label_test(runtime_c_example LABELS process)

# The bundle acting in its task through the C API, episode by episode as `efflow eval` acts
# (c_api_rollouts.cc): the same successes and episode lengths as eval.json of the run it was
# exported from.
add_executable(c_api_rollouts c_api_rollouts.cc)
target_link_libraries(c_api_rollouts PRIVATE efflow::core efflow::runtime CLI11::CLI11
                                             nlohmann_json::nlohmann_json)
add_dependencies(c_api_rollouts efflow_plugins)
add_test(NAME runtime_c_api_rollouts_equal_eval
         COMMAND bash -c "cd ${fixture} && ${fixture_efflow} eval run --checkpoint final --episodes 3 --nfe 1 > /dev/null && $<TARGET_FILE:c_api_rollouts> policy.efpb --task lift --variant D0 --episodes 3 --nfe 1 --max-steps 8 --out c_api_rollouts.json --compare run/eval.json")
set_tests_properties(runtime_c_api_rollouts_equal_eval PROPERTIES FIXTURES_REQUIRED runtime_bundle
                     TIMEOUT 300)
efflow_label_test(runtime_c_api_rollouts_equal_eval LABELS process)

# A program linking the runtime alone loads no simulator, dataset, config or plot library when
# it opens a bundle (the registry leaves out the task plugins, which need libefflow_sim).
add_executable(runtime_loads_no_simulator runtime_loads_no_simulator.c)
set_target_properties(runtime_loads_no_simulator PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)
target_link_libraries(runtime_loads_no_simulator PRIVATE efflow::runtime)
add_test(NAME runtime_loads_no_simulator
         COMMAND runtime_loads_no_simulator ${fixture}/policy.efpb)
set_tests_properties(runtime_loads_no_simulator PROPERTIES FIXTURES_REQUIRED runtime_bundle
                     TIMEOUT 120)
efflow_label_test(runtime_loads_no_simulator LABELS process)

# No heap allocation in the executed steps of act, and at most a recorded ceiling per decision
# (the count of benchmarks/results/runtime.md; it is to reach 0). Release only: a sanitizer's
# allocator and instrumentation allocate on their own.
add_executable(runtime_allocations runtime_allocations.c)
set_target_properties(runtime_allocations PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)
target_link_libraries(runtime_allocations PRIVATE efflow::runtime)
add_test(NAME runtime_allocations
         COMMAND runtime_allocations ${fixture}/policy.efpb ${fixture}/recording.txt 0)
# One thread, as a robot's control loop runs it (issue 27 part 4). With more, a worker's first
# turn at a product larger than it has seen grows its packing buffers once.
set_tests_properties(runtime_allocations PROPERTIES FIXTURES_REQUIRED runtime_bundle TIMEOUT 120
                     ENVIRONMENT EFFLOW_NUM_THREADS=1)
efflow_label_test(runtime_allocations LABELS process)

# Debian's python3 and numpy (not a user's pyenv in front of it on PATH).
find_program(EFFLOW_TEST_PYTHON3 NAMES python3 HINTS /usr/bin)
if(EFFLOW_TEST_PYTHON3)
  add_test(NAME runtime_python
           COMMAND bash -c "${EFFLOW_TEST_PYTHON3} ${CMAKE_SOURCE_DIR}/core/runtime/examples/act_from_recording.py ${fixture}/policy.efpb ${fixture}/recording.txt > ${fixture}/py_actions.txt && cmp ${fixture}/py_actions.txt ${fixture}/recording.txt.actions")
  set_tests_properties(runtime_python PROPERTIES FIXTURES_REQUIRED runtime_bundle TIMEOUT 120
    ENVIRONMENT "EFFLOW_RUNTIME_LIB=$<TARGET_FILE:efflow_runtime>;PYTHONPATH=${CMAKE_SOURCE_DIR}/core/runtime")
  efflow_label_test(runtime_python LABELS process)

  # A data-only experiment (a dataset of a task efflow does not simulate) trained, evaluated
  # offline, exported and acting from Python (data_only.sh).
  add_executable(write_foreign_dataset write_foreign_dataset.cc)
  target_link_libraries(write_foreign_dataset PRIVATE efflow::core)
  add_test(NAME runtime_data_only
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/data_only.sh $<TARGET_FILE:efflow>
                   $<TARGET_FILE:write_foreign_dataset> ${EFFLOW_TEST_PYTHON3} ${CMAKE_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/data_only)
  set_tests_properties(runtime_data_only PROPERTIES TIMEOUT 300
    ENVIRONMENT "EFFLOW_RUNTIME_LIB=$<TARGET_FILE:efflow_runtime>")
  efflow_label_test(runtime_data_only LABELS process)
endif()

# Against an install (pkg-config, find_package, the installed Python binding). It installs the
# whole build, so it needs everything built (as ctest after a full build has).
add_test(NAME runtime_installed
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/installed_test.sh ${CMAKE_BINARY_DIR}
                 ${CMAKE_SOURCE_DIR} ${fixture} ${CMAKE_CURRENT_BINARY_DIR}/installed_work)
set_tests_properties(runtime_installed PROPERTIES FIXTURES_REQUIRED runtime_bundle TIMEOUT 300)
efflow_label_test(runtime_installed LABELS process slow)
