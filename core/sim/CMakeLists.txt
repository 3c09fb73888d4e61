# core/sim: Bullet world, Panda, Ceres IK, controller, renderer and the Task interface.
target_sources(efflow_core PRIVATE
  controller.cc
  ik.cc
  panda.cc
  planar_geometry.cc
  renderer.cc
  staged_expert.cc
  toy_task.cc
  tabletop_task.cc
  world.cc)
target_include_directories(efflow_core PRIVATE ${BULLET_INCLUDE_DIRS})
target_link_libraries(efflow_core PRIVATE ${BULLET_LIBRARIES} Ceres::ceres ${OpenCV_LIBS}
                                          nlohmann_json::nlohmann_json)
