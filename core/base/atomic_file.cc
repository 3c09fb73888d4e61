#include "efflow/base/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <mutex>

#include "efflow/base/error.h"

namespace efflow {
namespace {

// Writes all of `bytes` to `fd`; false with errno set on failure.
bool write_all(int fd, std::string_view bytes) {
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      if (n == 0) errno = EIO;
      return false;
    }
    done += static_cast<size_t>(n);
  }
  return true;
}

// While any temporary of write_file_atomically exists, SIGINT, SIGTERM and SIGHUP are held
// back and delivered (to whatever handler was set before, default or not) once it has been
// renamed or removed: a Ctrl-C during eval.json's write must not leave .eval.json.tmp.<pid>
// behind. A process-wide handler rather than a signal mask, since a mask is per thread and the
// signal would go to another thread. Writers in several threads share one deferral.
class DeferredStopSignals {
 public:
  DeferredStopSignals() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (depth_++ > 0) return;
    pending_ = 0;
    struct sigaction hold = {};
    hold.sa_handler = [](int signal) { pending_ = signal; };
    hold.sa_flags = SA_RESTART;  // the write, fsync and close go on
    sigemptyset(&hold.sa_mask);
    for (size_t i = 0; i < kSignals.size(); ++i) ::sigaction(kSignals[i], &hold, &saved_[i]);
  }
  ~DeferredStopSignals() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (--depth_ > 0) return;
    for (size_t i = 0; i < kSignals.size(); ++i) ::sigaction(kSignals[i], &saved_[i], nullptr);
    if (pending_ != 0) ::raise(pending_);
  }
  DeferredStopSignals(const DeferredStopSignals&) = delete;
  DeferredStopSignals& operator=(const DeferredStopSignals&) = delete;

 private:
  static constexpr std::array<int, 3> kSignals = {SIGINT, SIGTERM, SIGHUP};
  static inline std::mutex mutex_;
  static inline int depth_ = 0;
  static inline std::array<struct sigaction, 3> saved_ = {};
  static inline volatile std::sig_atomic_t pending_ = 0;
};

}  // namespace

void write_file_atomically(const std::string& path, std::string_view bytes) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  const fs::path folder = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) {
    throw UserError(path + ": cannot write: folder '" + folder.string() + "' does not exist");
  }
  if (fs::is_directory(target, ec)) throw UserError(path + ": cannot write: it is a folder");
  // Per process, so that two writers of one file never share a temporary.
  // Appending (rather than chaining operator+) avoids a GCC 12 -Wrestrict false positive.
  std::string name = ".";
  name.append(target.filename().string()).append(".tmp.").append(std::to_string(::getpid()));
  const fs::path tmp = folder / name;
  const DeferredStopSignals deferred;
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw UserError(path + ": cannot write: " + std::strerror(errno));
  auto fail = [&](int error) {
    ::close(fd);
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw UserError(path + ": cannot write: " + std::strerror(error));
  };
  if (!write_all(fd, bytes)) fail(errno);
  if (::fsync(fd) != 0 && errno != EINVAL) fail(errno);
  if (::close(fd) != 0) {
    const int error = errno;
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw UserError(path + ": cannot write: " + std::strerror(error));
  }
  fs::rename(tmp, target, ec);
  if (ec) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw UserError(path + ": cannot write: " + ec.message());
  }
}

CheckedAppendFile::CheckedAppendFile(const std::string& path) : path_(path) {
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd_ < 0) throw UserError(path + ": cannot write: " + std::strerror(errno));
}

CheckedAppendFile::CheckedAppendFile(CheckedAppendFile&& other) noexcept
    : path_(std::move(other.path_)), fd_(other.fd_) {
  other.fd_ = -1;
}

CheckedAppendFile& CheckedAppendFile::operator=(CheckedAppendFile&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    path_ = std::move(other.path_);
    fd_ = other.fd_;
    other.fd_ = -1;
  }
  return *this;
}

CheckedAppendFile::~CheckedAppendFile() {
  if (fd_ >= 0) ::close(fd_);
}

void CheckedAppendFile::append(std::string_view text) {
  EFFLOW_CHECK(fd_ >= 0) << "CheckedAppendFile::append on a closed file";
  if (!write_all(fd_, text)) throw UserError(path_ + ": cannot write: " + std::strerror(errno));
}

}  // namespace efflow
