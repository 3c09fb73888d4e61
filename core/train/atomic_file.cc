#include "efflow/train/atomic_file.h"

#include <filesystem>
#include <fstream>

#include "efflow/tensor/error.h"

namespace efflow {

void write_file_atomically(const std::string& path, const std::string& text) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  const fs::path tmp = target.parent_path() / ("." + target.filename().string() + ".tmp");
  {
    std::ofstream f(tmp);
    if (!f) throw UserError(path + ": cannot write");
    f << text;
    if (!f.flush()) throw UserError(path + ": cannot write");
  }
  std::error_code ec;
  fs::rename(tmp, target, ec);
  if (ec) throw UserError(path + ": cannot write: " + ec.message());
}

}  // namespace efflow
