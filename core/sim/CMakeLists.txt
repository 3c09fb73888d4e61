# core/sim: Bullet world, Panda, Ceres IK, controller, renderer and the Task interface.
target_sources(efflow_core PRIVATE
  ik.cc
  panda.cc
  world.cc
  controller.cc)
target_include_directories(efflow_core PRIVATE ${BULLET_INCLUDE_DIRS})
target_link_libraries(efflow_core PRIVATE ${BULLET_LIBRARIES} Ceres::ceres)
