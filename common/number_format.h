// Numbers in messages: every digit a value needs, so that a value just outside a bound is not
// printed as the bound ("--severity: expected a number in [0, 1], found 1.0000001", not "found 1").
#pragma once

#include <string>

namespace idm {

/// `value` as printf's %g with as many significant digits (6 to 17) as it takes to read back the
/// same double: 1, 0.5, 100000, 1e+06, 1e-300, nan and inf as %g (and ToString) print them, but
/// 1.0000001 and 0.30000000000000004 in full.
std::string FormatNumber(double value);

/// The same for a float: 6 to 9 digits, read back as the same float.
std::string FormatNumber(float value);

}  // namespace idm
