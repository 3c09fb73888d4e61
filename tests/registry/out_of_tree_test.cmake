# Installs this efflow build into a scratch prefix, builds tests/plugin_fixtures/out_of_tree
# against it with find_package(efflow), and checks that the installed `efflow` finds the new
# plugins through EFFLOW_PLUGIN_PATH, describes them, composes configs from its installed
# share/efflow/configs (not from the source tree) and trains with the out-of-tree objective.
# Run as: cmake -DBUILD_DIR=... -DSOURCE_DIR=... -DWORK_DIR=... -P out_of_tree_test.cmake
file(REMOVE_RECURSE ${WORK_DIR})
set(prefix ${WORK_DIR}/prefix)

function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err
                  WORKING_DIRECTORY ${WORK_DIR})
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  set(out "${out}" PARENT_SCOPE)
endfunction()

file(MAKE_DIRECTORY ${WORK_DIR})
run(${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix})
set(installed_configs ${prefix}/share/efflow/configs)
foreach(file base/default.yaml experiments/toy_cfm.yaml)
  if(NOT EXISTS ${installed_configs}/${file})
    message(FATAL_ERROR "the install has no ${installed_configs}/${file}")
  endif()
endforeach()

# No build type given, as in README: efflow's package config must make it Release.
run(${CMAKE_COMMAND} -S ${SOURCE_DIR}/tests/plugin_fixtures/out_of_tree -B ${WORK_DIR}/build
    -DCMAKE_PREFIX_PATH=${prefix})
file(STRINGS ${WORK_DIR}/build/CMakeCache.txt build_type REGEX "^CMAKE_BUILD_TYPE:")
if(NOT build_type MATCHES "=Release$")
  message(FATAL_ERROR "an out-of-tree plugin without a build type is not Release: ${build_type}")
endif()
run(${CMAKE_COMMAND} --build ${WORK_DIR}/build)

set(library ${WORK_DIR}/build/efflow_plugin_oot_widgets.so)
if(NOT EXISTS ${library})
  message(FATAL_ERROR "the out-of-tree build did not produce ${library}")
endif()

# No LD_LIBRARY_PATH: the installed efflow finds its core libraries by its RPATH, as README's
# walkthrough relies on. A config path from the caller's environment would hide which configs/
# folder was used.
# test_widget (the scaler's kind) is a kind of the tests' own, so efflow is told to accept it.
set(efflow_env ${CMAKE_COMMAND} -E env --unset=EFFLOW_CONFIG_PATH --unset=LD_LIBRARY_PATH
    EFFLOW_PLUGIN_PATH=${WORK_DIR}/build EFFLOW_PLUGIN_KINDS=test_widget)
run(${efflow_env} ${prefix}/bin/efflow plugins --kind test_widget)
if(NOT out MATCHES "test_widget +scaler +0\\.3\\.0 +[^\n]*efflow_plugin_oot_widgets\\.so")
  message(FATAL_ERROR "`efflow plugins` does not list the out-of-tree plugin:\n${out}")
endif()
run(${efflow_env} ${prefix}/bin/efflow plugins describe scaler)
if(NOT out MATCHES "test_widget/scaler: multiplies by scale" OR
   NOT out MATCHES "scale +double +0\\.5 +the factor")
  message(FATAL_ERROR "`efflow plugins describe scaler` is not as expected:\n${out}")
endif()

# Configs outside any configs/ folder compose from the installed share/efflow/configs. A file
# that exists only there proves it is searched; a missing name proves the source tree is not.
set(elsewhere ${WORK_DIR}/elsewhere)
file(COPY ${installed_configs}/experiments/toy_cfm.yaml DESTINATION ${elsewhere})
file(WRITE ${installed_configs}/base/only_installed.yaml "name: from_the_install\n")
file(WRITE ${elsewhere}/marked.yaml "defaults: [base/default, base/only_installed]\n")
run(${efflow_env} ${prefix}/bin/efflow config ${elsewhere}/marked.yaml --no-check)
if(NOT out MATCHES "name: from_the_install" OR NOT out MATCHES "batch_size:")
  message(FATAL_ERROR "the installed efflow did not compose from ${installed_configs}:\n${out}")
endif()
file(WRITE ${elsewhere}/missing.yaml "defaults: [base/not_there]\n")
execute_process(COMMAND ${efflow_env} ${prefix}/bin/efflow config ${elsewhere}/missing.yaml --no-check
                WORKING_DIRECTORY ${WORK_DIR} RESULT_VARIABLE rc ERROR_VARIABLE err
                OUTPUT_QUIET)
string(FIND "${err}" "share/efflow/configs" installed_at)
string(FIND "${err}" "${SOURCE_DIR}/configs" source_at)
if(NOT rc EQUAL 2 OR installed_at EQUAL -1 OR NOT source_at EQUAL -1)
  message(FATAL_ERROR "a missing defaults entry should exit 2 naming the installed configs "
                      "and not ${SOURCE_DIR}/configs; got ${rc}:\n${err}")
endif()
run(${efflow_env} ${prefix}/bin/efflow config ${elsewhere}/toy_cfm.yaml --check)

# An out-of-tree objective trains end to end with the installed efflow and its configs.
run(${efflow_env} ${prefix}/bin/efflow train ${elsewhere}/toy_cfm.yaml
    "policy.objective={type: weighted_cfm, gamma: 2.0}" train.steps=20 train.log_every=10
    --out ${WORK_DIR}/run)
foreach(file config.yaml metrics.jsonl checkpoints/final.h5)
  if(NOT EXISTS ${WORK_DIR}/run/${file})
    message(FATAL_ERROR "training with the out-of-tree objective left no ${file}")
  endif()
endforeach()
file(READ ${WORK_DIR}/run/metrics.jsonl metrics)
if(NOT metrics MATCHES "\"weighted_cfm\"")
  message(FATAL_ERROR "metrics.jsonl has no weighted_cfm term:\n${metrics}")
endif()
message(STATUS "out-of-tree plugin built against ${prefix} and found; configs from "
               "${installed_configs}")
file(REMOVE_RECURSE ${WORK_DIR})
