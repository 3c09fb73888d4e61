# core/nn (engine layer): layers, initialisation, optimisers, checkpoints in memory. Their HDF5
# file form is data/checkpoint_file.h: the engine links no file format library.
target_sources(efflow_engine PRIVATE
  activation.cc
  adamw.cc
  conditional_unet1d.cc
  conv.cc
  ema.cc
  embedding.cc
  grad_clip.cc
  init.cc
  linear.cc
  module.cc
  normalization.cc
  resnet_encoder.cc
  schedule.cc
  sequential.cc
  serialize.cc)
