#!/usr/bin/env python3
"""Expected values for tests/geometry/smoothness_test.cpp.

The functions sparc() and dimensionless_jerk() / log_dimensionless_jerk() below follow the
published reference implementation (siva82kb/smoothness, smoothness.py; Balasubramanian, Melendez-
Calderon, Roby-Brami, Burdet 2015, "On the analysis of movement smoothness", J NeuroEng Rehabil
12:112), speed-profile variants, written out from the algorithm (the package cannot be fetched
here). Run with python3 + numpy (Debian: python3-numpy):

    /usr/bin/python3 tests/geometry/data/smoothness_reference.py

and paste the printed table into smoothness_test.cpp (kReference).
"""
import numpy as np


def sparc(movement, fs, padlevel=4, fc=10.0, amp_th=0.05):
    # Zero padding to the next power of two times 2^padlevel.
    nfft = int(pow(2, np.ceil(np.log2(len(movement))) + padlevel))
    f = np.arange(0, fs, fs / nfft)
    Mf = abs(np.fft.fft(movement, nfft))
    Mf = Mf / max(Mf)
    # Spectrum up to the cut-off frequency fc.
    fc_inx = ((f <= fc) * 1).nonzero()
    f_sel = f[fc_inx]
    Mf_sel = Mf[fc_inx]
    # Adaptive cut-off: from the first to the last point with magnitude >= amp_th.
    inx = ((Mf_sel >= amp_th) * 1).nonzero()[0]
    fc_inx = range(inx[0], inx[-1] + 1)
    f_sel = f_sel[fc_inx]
    Mf_sel = Mf_sel[fc_inx]
    # Negative arc length of the normalised spectrum.
    return -sum(np.sqrt(pow(np.diff(f_sel) / (f_sel[-1] - f_sel[0]), 2) +
                        pow(np.diff(Mf_sel), 2)))


def dimensionless_jerk(movement, fs):
    movement = np.array(movement)
    movement_peak = max(abs(movement))
    dt = 1. / fs
    movement_dur = len(movement) * dt
    jerk = np.diff(movement, 2) / pow(dt, 2)
    scale = pow(movement_dur, 3) / pow(movement_peak, 2)
    return -scale * sum(pow(jerk, 2)) * dt


def log_dimensionless_jerk(movement, fs):
    return -np.log(abs(dimensionless_jerk(movement, fs)))


def min_jerk_speed(t, t0, duration):
    tau = np.clip((t - t0) / duration, 0.0, 1.0)
    return 30.0 * tau**2 * (1.0 - tau)**2 / duration


def profiles():
    fs = 100.0
    t = np.arange(0, 101) / fs  # 0 .. 1 s, 101 samples
    yield "min_jerk", fs, min_jerk_speed(t, 0.0, 1.0)
    t = np.arange(-100, 101) / fs  # -1 .. 1 s, 201 samples
    yield "gaussian", fs, np.exp(-t**2 / (2 * 0.1**2))
    t = np.arange(0, 201) / fs  # 0 .. 2 s: two 1 s bells 0.6 s apart
    yield "two_bells", fs, min_jerk_speed(t, 0.0, 1.0) + min_jerk_speed(t, 0.6, 1.0)
    t = np.arange(0, 31) / 30.0  # 30 Hz, 1 s
    yield "min_jerk_30hz", 30.0, min_jerk_speed(t, 0.0, 1.0)


if __name__ == "__main__":
    for name, fs, v in profiles():
        print('{"%s", %.17g, %.17g},' % (name, sparc(v, fs), log_dimensionless_jerk(v, fs)))
