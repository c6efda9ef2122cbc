// Movement smoothness of sampled trajectories (`idm smooth`, docs/DIAGNOSTICS.md "smooth").
//
// Measures, for one trajectory dimension x[0..N-1] sampled at fs Hz:
//  * SPARC, the spectral arc length of the speed profile (Balasubramanian, Melendez-Calderon,
//    Roby-Brami, Burdet 2015, J NeuroEng Rehabil 12:112), exactly the algorithm of the authors'
//    reference implementation (siva82kb/smoothness, sparc()): magnitude spectrum of the speed
//    zero-padded to nfft = 2^(ceil(log2 N) + pad_level) points, normalised by its maximum, kept up
//    to fc, then from the first to the last bin with magnitude >= amplitude_threshold; SPARC =
//    -sum sqrt((df / (f_last - f_first))^2 + dM^2). Unitless, <= 0, closer to 0 = smoother.
//    fc is clamped to the Nyquist frequency fs/2 (the reference would wrap to mirrored bins).
//  * LDLJ, log dimensionless jerk of the speed profile (Balasubramanian et al. 2015, Hogan &
//    Sternad 2009), as the reference's log_dimensionless_jerk(): with dt = 1/fs, D = N dt,
//    v_peak = max |v| and jerk = second difference of v / dt^2,
//    LDLJ = -ln(D^3 / v_peak^2 * sum(jerk^2) dt). Unitless, closer to 0 = smoother.
//  * RMS jerk: sqrt(mean((third difference of x * fs^3)^2)), in x's units per s^3.
//  * jitter: share of the spectral energy of the mean-removed velocity above a cut-off frequency,
//    sum_{f_k > fc} |V_k|^2 / sum_{f_k > 0} |V_k|^2 over the one-sided spectrum (no padding), in
//    [0, 1].
// The speed of one dimension is |v| with v from x by central differences (one-sided at the ends).
// Spectra use Eigen's FFT (unsupported/Eigen/FFT). Undefined values are NaN: SPARC, LDLJ and
// jitter of a motionless trajectory (v = 0 throughout), every measure when N < 4.
#pragma once

#include <Eigen/Core>

namespace idm {

struct SparcOptions {
  double fc = 10.0;                   ///< cut-off frequency [Hz]
  double amplitude_threshold = 0.05;  ///< of the normalised magnitude spectrum
  int pad_level = 4;                  ///< zero padding: nfft = 2^(ceil(log2 N) + pad_level)
};

/// SPARC of a speed profile (N >= 2 samples at fs Hz); NaN when the speed is 0 throughout.
/// Throws InputError for fs <= 0, a negative pad level or a non-finite sample.
double Sparc(const Eigen::VectorXd& speed, double fs, const SparcOptions& options = {});

/// Dimensionless jerk of a speed profile (<= 0, the reference's dimensionless_jerk()); NaN when
/// the speed is 0 throughout or N < 3.
double DimensionlessJerk(const Eigen::VectorXd& speed, double fs);
/// -ln |DimensionlessJerk|.
double LogDimensionlessJerk(const Eigen::VectorXd& speed, double fs);

/// Velocity of positions x by central differences (one-sided at both ends), same length.
Eigen::VectorXd VelocityFromPositions(const Eigen::VectorXd& x, double fs);
/// RMS of the third difference of x times fs^3; NaN when N < 4.
double RmsJerk(const Eigen::VectorXd& x, double fs);
/// Share of the mean-removed velocity's spectral energy above cutoff_hz (see the file comment);
/// NaN when the velocity is constant. Throws InputError unless 0 < cutoff_hz < fs / 2.
double Jitter(const Eigen::VectorXd& x, double fs, double cutoff_hz);

struct SmoothnessOptions {
  SparcOptions sparc;
  double jitter_cutoff_hz = 5.0;
};

struct Smoothness {
  double sparc = 0, ldlj = 0, rms_jerk = 0, jitter = 0;
  double peak_speed = 0;  ///< max |v| [units/s]
  int samples = 0;
};

/// All measures of one position trajectory (N samples at fs Hz). Throws InputError for fs <= 0,
/// non-finite samples or an invalid jitter cut-off.
Smoothness MeasureSmoothness(const Eigen::VectorXd& x, double fs,
                             const SmoothnessOptions& options = {});

}  // namespace idm
