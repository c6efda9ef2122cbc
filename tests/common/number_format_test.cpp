// FormatNumber: %g's text where 6 digits read back the value, every needed digit otherwise.
#include "common/number_format.h"

#include <cmath>
#include <cstdlib>
#include <limits>

#include <gtest/gtest.h>

namespace {

TEST(FormatNumber, KeepsShortValuesAsPercentG) {
  EXPECT_EQ(idm::FormatNumber(1.0), "1");
  EXPECT_EQ(idm::FormatNumber(0.5), "0.5");
  EXPECT_EQ(idm::FormatNumber(100000.0), "100000");
  EXPECT_EQ(idm::FormatNumber(1e6), "1e+06");
  EXPECT_EQ(idm::FormatNumber(1e-300), "1e-300");
  EXPECT_EQ(idm::FormatNumber(-2.25), "-2.25");
  EXPECT_EQ(idm::FormatNumber(std::nan("")), "nan");
  EXPECT_EQ(idm::FormatNumber(std::numeric_limits<double>::infinity()), "inf");
}

TEST(FormatNumber, ValuesJustPastABoundKeepTheirDigits) {
  EXPECT_EQ(idm::FormatNumber(1.0000001), "1.0000001");
  EXPECT_EQ(idm::FormatNumber(0.1 + 0.2), "0.30000000000000004");
  EXPECT_EQ(idm::FormatNumber(std::nextafter(1.0, 2.0)), "1.0000000000000002");
  EXPECT_EQ(idm::FormatNumber(1.0000001f), "1.0000001");  // 1 + 2^-23 as a float
  for (double v : {1.0 / 3.0, 1e-7 + 1e-20, 123456789.123, -9.87654321e200, 4.9e-324}) {
    EXPECT_EQ(std::strtod(idm::FormatNumber(v).c_str(), nullptr), v) << idm::FormatNumber(v);
  }
}

}  // namespace
