# Sim tests build the task sources they test directly (plugins are otherwise only dlopen'ed).
function(efflow_add_task_test name task)
  efflow_add_test(${name} ${ARGN} ${CMAKE_SOURCE_DIR}/plugins/tasks/${task}/${task}_task.cc)
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR})
endfunction()
efflow_add_test(sim_panda_test panda_test.cc)
efflow_add_task_test(sim_dataset_test lift dataset_test.cc)
target_include_directories(sim_dataset_test PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(sim_dataset_test PRIVATE ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES})
efflow_add_task_test(sim_renderer_test stack renderer_test.cc)
# All six tasks in one typed suite (tests/sim/task_suite_test.cc).
efflow_add_test(sim_task_suite_test task_suite_test.cc
  ${CMAKE_SOURCE_DIR}/plugins/tasks/lift/lift_task.cc
  ${CMAKE_SOURCE_DIR}/plugins/tasks/stack/stack_task.cc
  ${CMAKE_SOURCE_DIR}/plugins/tasks/stack_three/stack_three_task.cc
  ${CMAKE_SOURCE_DIR}/plugins/tasks/square/square_task.cc
  ${CMAKE_SOURCE_DIR}/plugins/tasks/pick_place/pick_place_task.cc
  ${CMAKE_SOURCE_DIR}/plugins/tasks/push_t/push_t_task.cc
  ${CMAKE_SOURCE_DIR}/plugins/tasks/push_t/push_t_expert.cc)
target_include_directories(sim_task_suite_test PRIVATE ${CMAKE_SOURCE_DIR})
efflow_add_task_test(sim_push_t_test push_t push_t_test.cc
  ${CMAKE_SOURCE_DIR}/plugins/tasks/push_t/push_t_expert.cc)
