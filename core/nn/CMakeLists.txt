# core/nn: layers, initialisation, optimisers and checkpoints. HDF5 stays private
# (serialize.cc only) so that users of efflow::core do not need its headers.
target_sources(efflow_core PRIVATE
  activation.cc
  params.cc
  conditional_unet1d.cc
  conv.cc
  embedding.cc
  init.cc
  linear.cc
  module.cc
  normalization.cc
  sequential.cc)
target_sources(efflow_core PRIVATE adamw.cc ema.cc grad_clip.cc resnet_encoder.cc schedule.cc
  serialize.cc)
target_include_directories(efflow_core PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(efflow_core PRIVATE ${HDF5_LIBRARIES})
