// Files that readers (efflow eval, sweep status, reports, other processes, a later resume) may
// open at any moment are written whole or not at all, and a write that fails is one message.
// Every writer of efflow's outputs goes through here: the bytes go to a temporary file beside
// the target with every write and the close checked, are synced, and only then renamed over
// the target. A full disk ("No space left on device"), a read-only folder or a missing one is
// a UserError naming the file; the temporary file is removed and the old file stays as it was.
#pragma once

#include <string>
#include <string_view>

#include "efflow_export.h"

namespace efflow {

EFFLOW_EXPORT void write_file_atomically(const std::string& path, std::string_view bytes);

// An append-only file (metrics.jsonl) whose every line is checked: a failed write or flush is a
// UserError naming the file and the reason (errno), not a silently shorter log.
class EFFLOW_EXPORT CheckedAppendFile {
 public:
  CheckedAppendFile() = default;
  // Opens for appending (creating it); UserError naming the path when it cannot.
  explicit CheckedAppendFile(const std::string& path);
  CheckedAppendFile(CheckedAppendFile&& other) noexcept;
  CheckedAppendFile& operator=(CheckedAppendFile&& other) noexcept;
  CheckedAppendFile(const CheckedAppendFile&) = delete;
  CheckedAppendFile& operator=(const CheckedAppendFile&) = delete;
  ~CheckedAppendFile();
  // Writes `text` whole (retrying short writes) straight to the file.
  void append(std::string_view text);
  bool is_open() const { return fd_ >= 0; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  int fd_ = -1;
};

}  // namespace efflow
