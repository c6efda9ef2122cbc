#include "common/number_format.h"

#include <cstdio>
#include <cstdlib>

namespace idm {
namespace {

template <typename T>
std::string ShortestG(T value, int max_digits) {
  char buf[40];
  for (int digits = 6; digits <= max_digits; ++digits) {
    std::snprintf(buf, sizeof buf, "%.*g", digits, static_cast<double>(value));
    if (static_cast<T>(std::strtod(buf, nullptr)) == value) break;
  }
  return buf;  // NaN equals nothing: printed at max_digits, which %g prints as "nan"
}

}  // namespace

std::string FormatNumber(double value) { return ShortestG(value, 17); }
std::string FormatNumber(float value) { return ShortestG(value, 9); }

}  // namespace idm
