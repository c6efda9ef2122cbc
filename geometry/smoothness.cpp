#include "geometry/smoothness.h"

#include <cmath>
#include <complex>
#include <limits>
#include <vector>

#include <unsupported/Eigen/FFT>

#include "common/error.h"

namespace idm {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

void CheckSignal(const Eigen::VectorXd& x, double fs, const char* what) {
  if (!(fs > 0) || !std::isfinite(fs)) {
    ThrowInputError("smoothness", "sampling frequency", "a positive number [Hz]", ToString(fs));
  }
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    if (!std::isfinite(x[i])) {
      ThrowInputError("smoothness", std::string(what) + " sample " + std::to_string(i),
                      "a finite number", ToString(x[i]));
    }
  }
}

// |FFT| of `signal` zero-padded to n points (full spectrum, n bins).
std::vector<double> MagnitudeSpectrum(const Eigen::VectorXd& signal, int n) {
  std::vector<double> in(static_cast<size_t>(n), 0.0);
  for (Eigen::Index i = 0; i < signal.size() && i < n; ++i) in[static_cast<size_t>(i)] = signal[i];
  Eigen::FFT<double> fft;
  std::vector<std::complex<double>> out;
  fft.fwd(out, in);
  std::vector<double> mag(out.size());
  for (size_t k = 0; k < out.size(); ++k) mag[k] = std::abs(out[k]);
  return mag;
}

}  // namespace

double Sparc(const Eigen::VectorXd& speed, double fs, const SparcOptions& options) {
  CheckSignal(speed, fs, "speed");
  if (options.pad_level < 0 || options.pad_level > 10) {
    ThrowInputError("smoothness", "SPARC padding level", "0..10", ToString(options.pad_level));
  }
  if (!(options.fc > 0) || !(options.amplitude_threshold > 0 && options.amplitude_threshold < 1)) {
    ThrowInputError(
        "smoothness", "SPARC options", "fc > 0 and 0 < amplitude threshold < 1",
        "fc " + ToString(options.fc) + ", threshold " + ToString(options.amplitude_threshold));
  }
  const Eigen::Index n = speed.size();
  if (n < 2) return kNaN;
  // nfft = 2^(ceil(log2 N) + pad_level), as the reference.
  const int nfft =
      1 << (static_cast<int>(std::ceil(std::log2(static_cast<double>(n)))) + options.pad_level);
  std::vector<double> mag = MagnitudeSpectrum(speed, nfft);
  double peak = 0;
  for (double m : mag) peak = std::max(peak, m);
  if (!(peak > 0)) return kNaN;
  const double df = fs / nfft;
  const double fc = std::min(options.fc, fs / 2);
  // Bins 0 .. last with f <= fc; then the first / last of them at or above the threshold.
  int last_fc = 0;
  while (last_fc + 1 < nfft && (last_fc + 1) * df <= fc) ++last_fc;
  int first = -1, last = -1;
  for (int k = 0; k <= last_fc; ++k) {
    if (mag[static_cast<size_t>(k)] / peak >= options.amplitude_threshold) {
      if (first < 0) first = k;
      last = k;
    }
  }
  if (first < 0 || last == first) return 0.0;  // a single bin: no arc
  const double span = (last - first) * df;
  double arc = 0;
  for (int k = first + 1; k <= last; ++k) {
    const double dfn = df / span;
    const double dm = (mag[static_cast<size_t>(k)] - mag[static_cast<size_t>(k - 1)]) / peak;
    arc += std::sqrt(dfn * dfn + dm * dm);
  }
  return -arc;
}

double DimensionlessJerk(const Eigen::VectorXd& speed, double fs) {
  CheckSignal(speed, fs, "speed");
  const Eigen::Index n = speed.size();
  if (n < 3) return kNaN;
  const double peak = speed.cwiseAbs().maxCoeff();
  if (!(peak > 0)) return kNaN;
  const double dt = 1.0 / fs;
  const double duration = static_cast<double>(n) * dt;
  double sum = 0;
  for (Eigen::Index i = 0; i + 2 < n; ++i) {
    const double jerk = (speed[i + 2] - 2 * speed[i + 1] + speed[i]) / (dt * dt);
    sum += jerk * jerk;
  }
  const double scale = std::pow(duration, 3) / (peak * peak);
  return -scale * sum * dt;
}

double LogDimensionlessJerk(const Eigen::VectorXd& speed, double fs) {
  const double dj = DimensionlessJerk(speed, fs);
  if (std::isnan(dj)) return kNaN;
  return -std::log(std::abs(dj));
}

Eigen::VectorXd VelocityFromPositions(const Eigen::VectorXd& x, double fs) {
  CheckSignal(x, fs, "position");
  const Eigen::Index n = x.size();
  Eigen::VectorXd v = Eigen::VectorXd::Zero(n);
  if (n < 2) return v;
  v[0] = (x[1] - x[0]) * fs;
  v[n - 1] = (x[n - 1] - x[n - 2]) * fs;
  for (Eigen::Index i = 1; i + 1 < n; ++i) v[i] = (x[i + 1] - x[i - 1]) * fs / 2;
  return v;
}

double RmsJerk(const Eigen::VectorXd& x, double fs) {
  CheckSignal(x, fs, "position");
  const Eigen::Index n = x.size();
  if (n < 4) return kNaN;
  const double fs3 = fs * fs * fs;
  double sum = 0;
  for (Eigen::Index i = 0; i + 3 < n; ++i) {
    const double j = (x[i + 3] - 3 * x[i + 2] + 3 * x[i + 1] - x[i]) * fs3;
    sum += j * j;
  }
  return std::sqrt(sum / static_cast<double>(n - 3));
}

double Jitter(const Eigen::VectorXd& x, double fs, double cutoff_hz) {
  CheckSignal(x, fs, "position");
  if (!(cutoff_hz > 0 && cutoff_hz < fs / 2)) {
    ThrowInputError("smoothness", "jitter cut-off",
                    "0 < cut-off < fs/2 = " + ToString(fs / 2) + " Hz", ToString(cutoff_hz));
  }
  const Eigen::Index n = x.size();
  if (n < 4) return kNaN;
  Eigen::VectorXd v = VelocityFromPositions(x, fs);
  const double mean = v.mean();
  v.array() -= mean;
  // A constant velocity (rounding noise only) has no spectrum to share out.
  if (!(v.cwiseAbs().maxCoeff() > 1e-12 * std::max(1.0, std::abs(mean)))) return kNaN;
  const std::vector<double> mag = MagnitudeSpectrum(v, static_cast<int>(n));
  const double df = fs / static_cast<double>(n);
  double total = 0, above = 0;
  for (Eigen::Index k = 1; k <= n / 2; ++k) {
    const double e = mag[static_cast<size_t>(k)] * mag[static_cast<size_t>(k)];
    total += e;
    if (k * df > cutoff_hz) above += e;
  }
  if (!(total > 0)) return kNaN;
  return above / total;
}

Smoothness MeasureSmoothness(const Eigen::VectorXd& x, double fs,
                             const SmoothnessOptions& options) {
  CheckSignal(x, fs, "position");
  Smoothness s;
  s.samples = static_cast<int>(x.size());
  if (x.size() < 4) {
    s.sparc = s.ldlj = s.rms_jerk = s.jitter = s.peak_speed = kNaN;
    // Still validate the options.
    if (!(options.jitter_cutoff_hz > 0 && options.jitter_cutoff_hz < fs / 2)) {
      Jitter(Eigen::VectorXd::Zero(4), fs, options.jitter_cutoff_hz);
    }
    return s;
  }
  const Eigen::VectorXd speed = VelocityFromPositions(x, fs).cwiseAbs();
  s.peak_speed = speed.maxCoeff();
  s.sparc = Sparc(speed, fs, options.sparc);
  s.ldlj = LogDimensionlessJerk(speed, fs);
  s.rms_jerk = RmsJerk(x, fs);
  s.jitter = Jitter(x, fs, options.jitter_cutoff_hz);
  return s;
}

}  // namespace idm
