# core/sim (sim layer): Bullet world, Panda, Ceres IK, controller, renderer and the Task interface.
target_sources(efflow_sim PRIVATE
  controller.cc
  ik.cc
  panda.cc
  planar_geometry.cc
  renderer.cc
  staged_expert.cc
  toy_task.cc
  tabletop_task.cc
  world.cc)
target_include_directories(efflow_sim PRIVATE ${BULLET_INCLUDE_DIRS})
target_link_libraries(efflow_sim PRIVATE ${BULLET_LIBRARIES} Ceres::ceres ${OpenCV_LIBS}
                                         nlohmann_json::nlohmann_json)
