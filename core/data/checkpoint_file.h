// Checkpoint files: an nn::Archive (nn/serialize.h) saved to and loaded from one HDF5 file that
// h5py reads directly. Datasets are named by their archive path ("/params/final_conv.1.weight"),
// attributes are HDF5 attributes of their group.
//
// Saving builds the file in memory and writes it through write_file_atomically (a temporary
// file beside the target, renamed over it), so a crash or a full disk never leaves a
// half-written checkpoint. Each dataset carries the FNV-1a of its values (attribute
// efflow_fnv1a64), checked on load: a damaged value is a UserError naming it. Loading reads
// every dataset (float32 / float64 stay so; integer datasets become float64) and every scalar
// or string attribute, first in a child process (run_in_child_process, as datasets are): HDF5
// 1.10.8 can crash or loop on a damaged file, and such a file is then refused with one
// UserError naming it.
//
// In the data layer, the one library that links HDF5. Depends on: nn/serialize.h, base.
#pragma once

#include <string>

#include "efflow/nn/serialize.h"

namespace efflow::nn {

// UserError naming the file on failure; the old file, if any, is left as it was.
EFFLOW_EXPORT void save_archive(const Archive& archive, const std::string& file);
EFFLOW_EXPORT Archive load_archive(const std::string& file);

// One module per file, at the root ("/params/<name>", "/buffers/<name>").
EFFLOW_EXPORT void save_module(const Module& module, const std::string& file);
EFFLOW_EXPORT void load_module(Module& module, const std::string& file);

}  // namespace efflow::nn
