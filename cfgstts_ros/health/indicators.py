"""Classic gear condition indicators of a vibration signal (pure numpy).

- ``rms``: root mean square (signal unit).
- ``kurtosis``: normalised fourth moment of the mean-removed signal (3 for Gaussian).
- ``fm4``: kurtosis of the difference signal, the signal with the regular meshing
  components removed: the mesh harmonics h f_mesh and their first-order sidebands
  h f_mesh +- f_rot (Stewart's FM4; applied to a TSA or to the raw signal).
- ``sideband_energy_ratio``: energy of the sidebands h f_mesh +- k f_rot (k = 1..K) over
  the energy of the mesh harmonics h f_mesh, summed over harmonics (dimensionless).
- ``tsa``: time-synchronous average over revolutions of a gear, from tachometer pulse
  times (one pulse per revolution), resampled on a uniform angle grid.
- ``fm4_tsa``: Stewart's FM4 proper: kurtosis of a TSA's difference signal, the TSA
  without the mesh orders h Z and their first-order sidebands h Z +- 1 (Z the gear's
  tooth count, orders per revolution).

Frequencies in Hz, sample rates in Hz, times in s.
"""
from __future__ import annotations

import numpy as np


def rms(x) -> float:
    x = np.asarray(x, float)
    return float(np.sqrt(np.mean(x * x)))


def kurtosis(x) -> float:
    """Normalised fourth moment (Gaussian: 3); NaN for a constant signal."""
    d = np.asarray(x, float)
    d = d - d.mean()
    m2 = np.mean(d * d)
    return float(np.mean(d ** 4) / (m2 * m2)) if m2 > 0 else float("nan")


def _spectrum(x, fs: float):
    """Hann-windowed amplitude-squared spectrum (power per bin) and bin frequencies."""
    x = np.asarray(x, float)
    x = x - x.mean()
    w = np.hanning(len(x))
    X = np.fft.rfft(x * w)
    f = np.fft.rfftfreq(len(x), 1.0 / fs)
    return f, np.abs(X) ** 2 / np.sum(w * w)


def _band_power(f, P, fc: float, half_bw: float) -> float:
    sel = np.abs(f - fc) <= half_bw
    return float(P[sel].sum())


def sideband_energy_ratio(x, fs: float, f_mesh: float, f_rot: float, n_sidebands: int = 3,
                          harmonics=(1, 2), bandwidth_hz: float | None = None) -> float:
    """Sum over harmonics of sideband power / mesh-harmonic power (see module doc).

    bandwidth_hz: half-width of each line's band (default: 3 frequency bins, which holds a
    Hann window's main lobe, and at most f_rot / 3 so bands do not overlap).
    """
    f, P = _spectrum(x, fs)
    df = f[1] - f[0]
    hb = bandwidth_hz if bandwidth_hz is not None else min(3 * df, f_rot / 3)
    side = carrier = 0.0
    for h in harmonics:
        fc = h * f_mesh
        if fc + n_sidebands * f_rot >= fs / 2:
            continue
        carrier += _band_power(f, P, fc, hb)
        for k in range(1, n_sidebands + 1):
            side += _band_power(f, P, fc - k * f_rot, hb) + _band_power(f, P, fc + k * f_rot, hb)
    return side / carrier if carrier > 0 else float("nan")


def difference_signal(x, fs: float, f_mesh: float, f_rot: float,
                      bandwidth_hz: float | None = None) -> np.ndarray:
    """x without its mean, mesh harmonics and their first-order sidebands (FFT masking)."""
    x = np.asarray(x, float)
    X = np.fft.rfft(x - x.mean())
    f = np.fft.rfftfreq(len(x), 1.0 / fs)
    df = f[1] - f[0]
    hb = bandwidth_hz if bandwidth_hz is not None else max(1.5 * df, 1e-12)
    mask = np.ones(len(f), bool)
    h = 1
    while h * f_mesh - f_rot < fs / 2:
        for fc in (h * f_mesh - f_rot, h * f_mesh, h * f_mesh + f_rot):
            mask &= np.abs(f - fc) > hb
        h += 1
    return np.fft.irfft(X * mask, n=len(x))


def fm4(x, fs: float, f_mesh: float, f_rot: float, bandwidth_hz: float | None = None) -> float:
    """FM4: kurtosis of the difference signal (3 for a healthy, Gaussian-like residual)."""
    return kurtosis(difference_signal(x, fs, f_mesh, f_rot, bandwidth_hz))


def tsa(x, t, pulse_times, samples_per_rev: int = 256) -> np.ndarray:
    """Time-synchronous average (samples_per_rev,) over the complete revolutions between
    consecutive pulse times (s); x sampled at times t (s). NaN-filled if < 1 revolution."""
    x = np.asarray(x, float)
    t = np.asarray(t, float)
    p = np.asarray(pulse_times, float)
    p = p[(p >= t[0]) & (p <= t[-1])]
    if len(p) < 2:
        return np.full(samples_per_rev, np.nan)
    u = np.arange(samples_per_rev) / samples_per_rev
    revs = [np.interp(p[i] + u * (p[i + 1] - p[i]), t, x) for i in range(len(p) - 1)]
    return np.mean(revs, axis=0)


def fm4_tsa(avg, teeth: int) -> float:
    """FM4 of a TSA (one revolution, uniformly sampled): kurtosis without the mesh orders
    h teeth and h teeth +- 1 (orders per revolution)."""
    a = np.asarray(avg, float)
    X = np.fft.rfft(a - a.mean())
    orders = np.arange(len(X))
    mask = np.ones(len(X), bool)
    for h in range(1, len(X) // teeth + 2):
        for o in (h * teeth - 1, h * teeth, h * teeth + 1):
            mask &= orders != o
    return kurtosis(np.fft.irfft(X * mask, n=len(a)))


def condition_indicators(x, fs: float, f_mesh: float, f_rot: float) -> dict[str, float]:
    """RMS, kurtosis, FM4 and sideband energy ratio of one signal (see module doc)."""
    return {"rms": rms(x), "kurtosis": kurtosis(x), "fm4": fm4(x, fs, f_mesh, f_rot),
            "sideband_energy_ratio": sideband_energy_ratio(x, fs, f_mesh, f_rot)}
