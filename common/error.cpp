#include "common/error.h"

namespace idm {
namespace {

std::string FormatInputError(const std::string& file, const std::string& field,
                             const std::string& expected, const std::string& found) {
  std::string msg;
  auto add = [&msg](const std::string& part) {
    if (part.empty()) return;
    if (!msg.empty()) msg += ": ";
    msg += part;
  };
  add(file);
  add(field);
  std::string tail;
  if (!expected.empty()) tail = "expected " + expected;
  if (!found.empty()) tail += (tail.empty() ? "found " : ", found ") + found;
  add(tail);
  return msg;
}

}  // namespace

InputError::InputError(std::string file, std::string field, std::string expected, std::string found)
    : std::runtime_error(FormatInputError(file, field, expected, found)),
      file_(std::move(file)),
      field_(std::move(field)),
      expected_(std::move(expected)),
      found_(std::move(found)) {}

void ThrowInputError(const std::string& file, const std::string& field, const std::string& expected,
                     const std::string& found) {
  throw InputError(file, field, expected, found);
}

std::string JoinList(const std::vector<std::string>& items, const std::string& separator) {
  std::string out;
  for (size_t i = 0; i < items.size(); ++i) out += (i ? separator : "") + items[i];
  return out;
}

namespace internal {
void AssertFail(const char* expr, const char* file, int line, const std::string& msg) {
  std::ostringstream os;
  os << "internal error: " << expr << " failed at " << file << ":" << line;
  if (!msg.empty()) os << ": " << msg;
  throw InternalError(os.str());
}
}  // namespace internal

}  // namespace idm
