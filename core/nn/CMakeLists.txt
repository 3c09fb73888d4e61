# core/nn: layers, initialisation, optimisers and checkpoints. HDF5 stays private
# (serialize.cc only) so that users of efflow::core do not need its headers.
target_sources(efflow_core PRIVATE
  activation.cc
  conditional_unet1d.cc
  conv.cc
  embedding.cc
  init.cc
  linear.cc
  module.cc
  normalization.cc
  sequential.cc)
