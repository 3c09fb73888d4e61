# efflow's core, as layered shared libraries. Each layer links only the layers below it, and
# each folder belongs to exactly one layer (tests/layering checks that every #include follows
# this picture):
#
#   base     base/                         errors, typed parameters, config trees, child
#                                          processes, atomic files, version
#   engine   tensor/ nn/ equi/             tensors and autodiff, layers, optimisers, C_N
#   policy   policy/ registry/ runtime/    the four interfaces, Policy, plugin loading, policy
#                                          bundles and the decision runtime
#   config   config/                       YAML: composition, overrides (yaml-cpp)
#   data     data/                         HDF5 datasets and checkpoint files (HDF5)
#   sim      sim/                          Bullet world, Panda, IK, renderer (Bullet, Ceres, OpenCV)
#   train    train/                        experiments, training, evaluation, collection
#   lab      lab/                          sweeps, reports and plots (PLplot)
#
# config, data and sim sit side by side above policy and do not include each other. A robot's
# controller links libefflow_runtime (runtime/), which needs only base, engine and policy, and
# so none of Bullet, Ceres, OpenCV, HDF5, yaml-cpp or PLplot. efflow::core is every layer, for
# the `efflow` command, the tests and plugins built against an older efflow.
#
# The folders add their sources to their layer's target (core/<folder>/CMakeLists.txt).

# efflow_add_layer(NAME [DEPENDS layer...]): libefflow_NAME, target efflow::NAME.
function(efflow_add_layer name)
  cmake_parse_arguments(PARSE_ARGV 1 arg "" "" "DEPENDS")
  add_library(efflow_${name} SHARED)
  add_library(efflow::${name} ALIAS efflow_${name})
  set_target_properties(efflow_${name} PROPERTIES OUTPUT_NAME efflow_${name} EXPORT_NAME ${name})
  target_include_directories(efflow_${name} PUBLIC
    $<BUILD_INTERFACE:${EFFLOW_GENERATED_INCLUDE}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_compile_definitions(efflow_${name} PRIVATE EFFLOW_VERSION_STRING="${PROJECT_VERSION}")
  foreach(below ${arg_DEPENDS})
    target_link_libraries(efflow_${name} PUBLIC efflow_${below})
  endforeach()
  set_property(GLOBAL APPEND PROPERTY EFFLOW_LAYERS efflow_${name})
endfunction()

efflow_add_layer(base)
efflow_add_layer(engine DEPENDS base)
efflow_add_layer(policy DEPENDS engine)
efflow_add_layer(config DEPENDS policy)
efflow_add_layer(data DEPENDS policy)
efflow_add_layer(sim DEPENDS policy)
efflow_add_layer(train DEPENDS config data sim)
efflow_add_layer(lab DEPENDS train)

# One export header for every layer: on ELF platforms EFFLOW_EXPORT is default visibility both
# when a layer is built and when it is used, so the layers can share it.
generate_export_header(efflow_base BASE_NAME EFFLOW
                       EXPORT_FILE_NAME ${EFFLOW_GENERATED_INCLUDE}/efflow_export.h)
target_link_libraries(efflow_engine PUBLIC Eigen3::Eigen PRIVATE Threads::Threads)
target_link_libraries(efflow_base PRIVATE Threads::Threads)

add_library(efflow_core INTERFACE)
add_library(efflow::core ALIAS efflow_core)
set_target_properties(efflow_core PROPERTIES EXPORT_NAME core)
target_link_libraries(efflow_core INTERFACE efflow_lab)

foreach(folder base tensor nn equi policy registry runtime config data sim train lab)
  add_subdirectory(${folder})
endforeach()
