# Sim tests drive tasks directly (plugins are otherwise only dlopen'ed): they link the tasks'
# object libraries, <task>_code (plugins/CMakeLists.txt, efflow_add_task), compiled once.
function(efflow_add_task_test name)
  cmake_parse_arguments(PARSE_ARGV 1 arg "" "" "TASKS;LABELS")
  efflow_add_test(${name} ${arg_UNPARSED_ARGUMENTS} LABELS ${arg_LABELS})
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR})
  foreach(task ${arg_TASKS})
    target_link_libraries(${name} PRIVATE ${task}_code)
  endforeach()
endfunction()
efflow_add_test(sim_panda_test panda_test.cc)
efflow_add_task_test(sim_dataset_test dataset_test.cc TASKS lift)
target_include_directories(sim_dataset_test PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(sim_dataset_test PRIVATE ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES})
efflow_add_task_test(sim_renderer_test renderer_test.cc TASKS stack)
efflow_add_task_test(sim_renderer_speed_test renderer_speed_test.cc TASKS stack LABELS speed)
# All six tasks in one typed suite (tests/sim/task_suite_test.cc).
efflow_add_task_test(sim_task_suite_test task_suite_test.cc
                     TASKS lift stack stack_three square pick_place push_t)
efflow_add_task_test(sim_push_t_test push_t_test.cc TASKS push_t)
