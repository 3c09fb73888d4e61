# Installs this efflow build into a scratch prefix, builds tests/plugin_fixtures/out_of_tree
# against it with find_package(efflow), and checks that the installed `efflow` finds the new
# plugins through EFFLOW_PLUGIN_PATH, describes them and trains with the out-of-tree objective.
# Run as: cmake -DBUILD_DIR=... -DSOURCE_DIR=... -DWORK_DIR=... -P out_of_tree_test.cmake
file(REMOVE_RECURSE ${WORK_DIR})
set(prefix ${WORK_DIR}/prefix)

function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  set(out "${out}" PARENT_SCOPE)
endfunction()

run(${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix})
run(${CMAKE_COMMAND} -S ${SOURCE_DIR}/tests/plugin_fixtures/out_of_tree -B ${WORK_DIR}/build
    -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_BUILD_TYPE=Release)
run(${CMAKE_COMMAND} --build ${WORK_DIR}/build)

set(library ${WORK_DIR}/build/efflow_plugin_oot_widgets.so)
if(NOT EXISTS ${library})
  message(FATAL_ERROR "the out-of-tree build did not produce ${library}")
endif()

# The installed binary has no RPATH into the scratch prefix, hence LD_LIBRARY_PATH.
set(efflow_env ${CMAKE_COMMAND} -E env EFFLOW_PLUGIN_PATH=${WORK_DIR}/build
    LD_LIBRARY_PATH=${prefix}/lib:${prefix}/lib64)
run(${efflow_env} ${prefix}/bin/efflow plugins --kind test_widget)
if(NOT out MATCHES "test_widget +scaler +0\\.3\\.0 +[^\n]*efflow_plugin_oot_widgets\\.so")
  message(FATAL_ERROR "`efflow plugins` does not list the out-of-tree plugin:\n${out}")
endif()
run(${efflow_env} ${prefix}/bin/efflow plugins describe scaler)
if(NOT out MATCHES "test_widget/scaler: multiplies by scale" OR
   NOT out MATCHES "scale +double +0\\.5 +the factor")
  message(FATAL_ERROR "`efflow plugins describe scaler` is not as expected:\n${out}")
endif()
# An out-of-tree objective trains end to end with the installed efflow.
run(${efflow_env} ${prefix}/bin/efflow train ${SOURCE_DIR}/configs/experiments/toy_cfm.yaml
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
message(STATUS "out-of-tree plugin built against ${prefix} and found:\n${out}")
file(REMOVE_RECURSE ${WORK_DIR})
