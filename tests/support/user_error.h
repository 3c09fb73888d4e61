// The message of the UserError that `body` throws, for tests of bad input: the test fails (and
// the message is "") when `body` throws nothing; any other exception propagates and fails it.
#pragma once

#include <gtest/gtest.h>

#include <string>

#include "efflow/base/error.h"

namespace efflow::test_support {

template <class Body>
std::string user_error(Body&& body) {
  try {
    body();
  } catch (const UserError& error) {
    return error.what();
  }
  ADD_FAILURE() << "expected a UserError";
  return "";
}

}  // namespace efflow::test_support
