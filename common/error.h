// Error reporting for the whole toolkit.
//
// Two kinds of failure, following COLMAP/Drake:
//  * bad user input (a file, a flag, a JSON field) throws idm::InputError, whose message names the
//    file, the field, what was expected and what was found, so a user can fix the input;
//  * broken invariants inside the library (a bug) throw idm::InternalError via IDM_ASSERT.
// Library code never calls exit() or abort(); the CLI maps InputError to exit code 1 and usage
// errors to exit code 2.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace idm {

/// Bad user input. what() reads "<file>: <field>: expected <expected>, found <found>" with empty
/// parts left out.
class InputError : public std::runtime_error {
 public:
  InputError(std::string file, std::string field, std::string expected, std::string found);

  const std::string& file() const { return file_; }
  const std::string& field() const { return field_; }
  const std::string& expected() const { return expected_; }
  const std::string& found() const { return found_; }

 private:
  std::string file_, field_, expected_, found_;
};

/// A broken internal invariant (a bug in the toolkit, not in the input).
class InternalError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

/// Throws InputError(file, field, expected, found).
[[noreturn]] void ThrowInputError(const std::string& file, const std::string& field,
                                  const std::string& expected, const std::string& found);

namespace internal {
[[noreturn]] void AssertFail(const char* expr, const char* file, int line, const std::string& msg);
}  // namespace internal

/// "a, b, c": names joined for messages ("one of " + JoinList(names)); "" for none.
std::string JoinList(const std::vector<std::string>& items, const std::string& separator = ", ");

/// Streams any value into a string (for "found" parts of messages).
template <typename T>
std::string ToString(const T& value) {
  std::ostringstream os;
  os << value;
  return os.str();
}

}  // namespace idm

/// Checks an internal invariant; on failure throws idm::InternalError with the expression, the
/// source location and an optional message (streamed).
#define IDM_ASSERT(cond, ...)                                                        \
  do {                                                                               \
    if (!(cond)) {                                                                   \
      std::ostringstream idm_assert_os__;                                            \
      idm_assert_os__ << "" __VA_ARGS__;                                             \
      ::idm::internal::AssertFail(#cond, __FILE__, __LINE__, idm_assert_os__.str()); \
    }                                                                                \
  } while (false)
