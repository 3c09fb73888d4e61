# Sim tests build the task sources they test directly (plugins are otherwise only dlopen'ed).
function(efflow_add_task_test name task)
  efflow_add_test(${name} ${ARGN} ${CMAKE_SOURCE_DIR}/plugins/tasks/${task}/${task}_task.cc)
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR})
endfunction()
efflow_add_test(sim_panda_test panda_test.cc)
efflow_add_task_test(sim_lift_test lift lift_test.cc)
efflow_add_task_test(sim_stack_test stack stack_test.cc)
