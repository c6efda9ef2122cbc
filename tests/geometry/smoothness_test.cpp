// SPARC, LDLJ, RMS jerk and jitter (geometry/smoothness.h).
//
// The expected SPARC / LDLJ values come from the published reference algorithm
// (siva82kb/smoothness: sparc(), log_dimensionless_jerk()), written out in
// tests/geometry/data/smoothness_reference.py and run with python3 + numpy 1.24 (Debian
// python3-numpy):  /usr/bin/python3 tests/geometry/data/smoothness_reference.py
// which printed the kReference table below (name, SPARC, LDLJ). The profiles are rebuilt here
// exactly as in that script.
#include "geometry/smoothness.h"

#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "common/error.h"

namespace idm {
namespace {

struct Reference {
  const char* name;
  double sparc, ldlj;
};

// Output of smoothness_reference.py.
constexpr Reference kReference[] = {
    {"min_jerk", -1.405829324421465, -5.3016332480981632},
    {"gaussian", -1.4153354515508998, -9.2826779052701234},
    {"two_bells", -1.7639933250216286, -7.6980153364597346},
    {"min_jerk_30hz", -1.4004127487594757, -5.2509012587007682},
};

double MinJerkSpeed(double t, double t0, double duration) {
  const double tau = std::clamp((t - t0) / duration, 0.0, 1.0);
  return 30.0 * tau * tau * (1 - tau) * (1 - tau) / duration;
}

// The profiles of smoothness_reference.py, profiles().
Eigen::VectorXd Profile(const std::string& name, double* fs) {
  Eigen::VectorXd v;
  if (name == "min_jerk") {
    *fs = 100;
    v.resize(101);
    for (int i = 0; i <= 100; ++i) v[i] = MinJerkSpeed(i / 100.0, 0, 1);
  } else if (name == "gaussian") {
    *fs = 100;
    v.resize(201);
    for (int i = -100; i <= 100; ++i) {
      const double t = i / 100.0;
      v[i + 100] = std::exp(-t * t / (2 * 0.1 * 0.1));
    }
  } else if (name == "two_bells") {
    *fs = 100;
    v.resize(201);
    for (int i = 0; i <= 200; ++i) {
      const double t = i / 100.0;
      v[i] = MinJerkSpeed(t, 0, 1) + MinJerkSpeed(t, 0.6, 1);
    }
  } else {
    *fs = 30;
    v.resize(31);
    for (int i = 0; i <= 30; ++i) v[i] = MinJerkSpeed(i / 30.0, 0, 1);
  }
  return v;
}

TEST(Smoothness, SparcAndLdljMatchTheReferenceImplementation) {
  for (const Reference& r : kReference) {
    double fs = 0;
    const Eigen::VectorXd v = Profile(r.name, &fs);
    EXPECT_NEAR(Sparc(v, fs), r.sparc, 1e-9) << r.name;
    EXPECT_NEAR(LogDimensionlessJerk(v, fs), r.ldlj, 1e-9) << r.name;
  }
}

TEST(Smoothness, MinimumJerkAnchors) {
  // LDLJ of a minimum-jerk movement tends to -ln(720 / 1.875^2) = -ln(204.8) (dimensionless jerk
  // 720 with the amplitude, peak speed 1.875 A / D) as the sampling gets finer (the reference's
  // duration N dt and its second differences leave 0.04 % here).
  const int fs = 1000;
  Eigen::VectorXd v(fs + 1);
  for (int i = 0; i <= fs; ++i) v[i] = MinJerkSpeed(static_cast<double>(i) / fs, 0, 1);
  EXPECT_NEAR(LogDimensionlessJerk(v, fs), -std::log(204.8), 3e-3);
  // SPARC of a single minimum-jerk bell: about -1.40 with the defaults (fc 10 Hz, threshold 0.05,
  // padding 4), whatever the sampling rate.
  EXPECT_NEAR(Sparc(v, fs), -1.40, 0.01);
  // Two bells (a sub-movement) are less smooth than one, by both measures.
  double fs2 = 0;
  const Eigen::VectorXd two = Profile("two_bells", &fs2);
  const Eigen::VectorXd one = Profile("min_jerk", &fs2);
  EXPECT_LT(Sparc(two, fs2), Sparc(one, fs2));
  EXPECT_LT(LogDimensionlessJerk(two, fs2), LogDimensionlessJerk(one, fs2));
}

TEST(Smoothness, MeasuresOfPositionTrajectories) {
  // Minimum-jerk position x(t) = 10 t^3 - 15 t^4 + 6 t^5 over 1 s at 100 Hz.
  const double fs = 100;
  Eigen::VectorXd x(101);
  for (int i = 0; i <= 100; ++i) {
    const double t = i / fs;
    x[i] = 10 * std::pow(t, 3) - 15 * std::pow(t, 4) + 6 * std::pow(t, 5);
  }
  const Smoothness s = MeasureSmoothness(x, fs);
  EXPECT_EQ(s.samples, 101);
  EXPECT_NEAR(s.peak_speed, 1.875, 1e-3);
  EXPECT_NEAR(s.sparc, -1.40, 0.02);
  EXPECT_NEAR(s.ldlj, -5.30, 0.05);
  // Jerk = 60 - 360 t + 360 t^2: RMS over [0,1] = sqrt(720) = 26.83; the third differences
  // cover [1.5 dt, 1 - 1.5 dt] only, missing the largest values at the ends (-4 %).
  EXPECT_NEAR(s.rms_jerk, std::sqrt(720.0), 0.05 * std::sqrt(720.0));
  // A smooth bell has almost no energy above 5 Hz.
  EXPECT_LT(s.jitter, 0.01);

  // Adding an 8 Hz tremor (below SPARC's fc, above the jitter cut-off): more jerk, more jitter,
  // lower SPARC and LDLJ.
  Eigen::VectorXd shaky = x;
  for (int i = 0; i <= 100; ++i) shaky[i] += 0.005 * std::sin(2 * M_PI * 8 * i / fs);
  const Smoothness t = MeasureSmoothness(shaky, fs);
  EXPECT_GT(t.rms_jerk, 5 * s.rms_jerk);
  EXPECT_GT(t.jitter, 0.05);
  EXPECT_LT(t.ldlj, s.ldlj);
  EXPECT_LT(t.sparc, s.sparc);

  // Pure 12 Hz sine: (almost) all the velocity energy is above 5 Hz.
  Eigen::VectorXd sine(200);
  for (int i = 0; i < 200; ++i) sine[i] = std::sin(2 * M_PI * 12 * i / fs);
  EXPECT_GT(Jitter(sine, fs, 5.0), 0.95);
}

TEST(Smoothness, UndefinedAndInvalidInputs) {
  const Eigen::VectorXd still = Eigen::VectorXd::Constant(50, 0.3);
  const Smoothness s = MeasureSmoothness(still, 30);
  EXPECT_TRUE(std::isnan(s.sparc));
  EXPECT_TRUE(std::isnan(s.ldlj));
  EXPECT_TRUE(std::isnan(s.jitter));
  EXPECT_NEAR(s.rms_jerk, 0.0, 1e-9);
  EXPECT_EQ(s.peak_speed, 0.0);
  EXPECT_TRUE(std::isnan(MeasureSmoothness(Eigen::VectorXd::Ones(3), 30).sparc));

  Eigen::VectorXd bad = Eigen::VectorXd::LinSpaced(10, 0, 1);
  EXPECT_THROW(MeasureSmoothness(bad, 0), InputError);
  EXPECT_THROW(Jitter(bad, 30, 15), InputError);  // at Nyquist
  bad[3] = std::nan("");
  EXPECT_THROW(MeasureSmoothness(bad, 30), InputError);
  SparcOptions o;
  o.pad_level = -1;
  EXPECT_THROW(Sparc(Eigen::VectorXd::Ones(10), 30, o), InputError);
}

}  // namespace
}  // namespace idm
