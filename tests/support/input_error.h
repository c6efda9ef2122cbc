// Runs a callable that must throw idm::InputError and returns the error, so a test can check
// its file, field, expected and found parts; a failed expectation when it throws none.
#pragma once

#include <gtest/gtest.h>

#include "common/error.h"

namespace idm::testing {

template <typename F>
idm::InputError ErrorOf(F f) {
  try {
    f();
  } catch (const idm::InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError";
  return idm::InputError("", "", "", "");
}

}  // namespace idm::testing
