// Shared helpers of the libFuzzer targets: run a step and accept efflow::UserError (bad input
// is expected to be refused that way); anything else escapes and is a finding. Files for the
// HDF5 readers go to one temporary path per process under /tmp.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "efflow/base/error.h"

namespace efflow::fuzz {

// Runs f(); a UserError is the expected answer to bad input and is swallowed. Returns whether
// f() completed.
template <class F>
bool attempt(F&& f) {
  try {
    f();
    return true;
  } catch (const efflow::UserError&) {
    return false;
  }
}

// "/tmp/efflow_fuzz_<tag>_<pid><suffix>", the same for every input of this process.
inline const std::string& temp_path(const char* tag, const char* suffix) {
  static const std::string path = std::string("/tmp/efflow_fuzz_") + tag + "_" +
                                  std::to_string(static_cast<long>(getpid())) + suffix;
  return path;
}

// Writes the input to `path` (replacing it); aborts when /tmp is not writable, since then
// nothing is being tested.
inline void write_file(const std::string& path, const uint8_t* data, size_t size) {
  std::FILE* file = std::fopen(path.c_str(), "wb");
  if (file == nullptr || (size > 0 && std::fwrite(data, 1, size, file) != size) ||
      std::fclose(file) != 0) {
    std::fprintf(stderr, "fuzz: cannot write %s\n", path.c_str());
    std::abort();
  }
}

// A violated invariant that is not an exception (e.g. a dump that does not load again).
[[noreturn]] inline void finding(const std::string& what) {
  std::fprintf(stderr, "fuzz finding: %s\n", what.c_str());
  std::abort();
}

}  // namespace efflow::fuzz
