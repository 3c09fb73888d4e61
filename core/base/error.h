// Errors and checks shared by all of efflow (base/ is the lowest layer, so they live here).
//
// - UserError: bad user input (config, file, CLI, plugin). Its message names the file, key or
//   path and what was expected; the CLI prints it as one line and exits with code 2.
// - EFFLOW_CHECK(cond) << "context": an always-on internal invariant. A failure is a bug in
//   efflow (or a plugin), never a user mistake; it throws InternalError with file:line.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

#include "efflow_export.h"

namespace efflow {

class EFFLOW_EXPORT UserError : public std::runtime_error {
 public:
  explicit UserError(const std::string& message) : std::runtime_error(message) {}
};

class EFFLOW_EXPORT InternalError : public std::logic_error {
 public:
  explicit InternalError(const std::string& message) : std::logic_error(message) {}
};

// What the exception being handled says, whatever it is; call only inside a catch block. For
// messages about code outside efflow (a plugin) that may throw anything.
inline std::string current_exception_text() {
  try {
    throw;
  } catch (const std::exception& error) {
    return error.what();
  } catch (...) {
    return "an exception that is not a std::exception";
  }
}

namespace detail {
// Collects the streamed message and throws from its destructor-less finisher.
class CheckFailure {
 public:
  CheckFailure(const char* file, int line, const char* condition) {
    stream_ << file << ":" << line << ": check failed: " << condition << " ";
  }
  template <class T>
  CheckFailure& operator<<(const T& value) {
    stream_ << value;
    return *this;
  }
  [[noreturn]] void raise() const { throw InternalError(stream_.str()); }

 private:
  std::ostringstream stream_;
};
struct CheckRaiser {
  // Lower precedence than << so the whole message is streamed before raising.
  [[noreturn]] void operator&(const CheckFailure& failure) const { failure.raise(); }
};
}  // namespace detail

}  // namespace efflow

#define EFFLOW_CHECK(condition)             \
  if (__builtin_expect(!!(condition), 1)) { \
  } else                                    \
    ::efflow::detail::CheckRaiser() & ::efflow::detail::CheckFailure(__FILE__, __LINE__, #condition)
