"""2. The first bending mode per cage height from free-decay windows of the
gauge signal (damped-sinusoid fits), see the package docs."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from rackfeeder.identify.log import FloatArray, Log, runs
from rackfeeder.identify.numerics import covariance, lstsq


@dataclass(frozen=True)
class ModalEstimate:
    """First-mode estimate from one free-decay window of the gauge signal."""

    kappa: float  # mean measured x_K / l
    f: float  # natural frequency |lambda| / (2 pi) [Hz]
    f_stderr: float
    zeta: float  # damping ratio
    zeta_stderr: float
    t_start: float  # window [s]
    t_end: float
    amplitude: float  # gauge amplitude at the window start [m]
    rms: float  # rms residual of the damped-sinusoid fit [m]
    segment: int


def fit_damped_sinusoid(
    t: npt.ArrayLike, g: npt.ArrayLike
) -> tuple[float, float, float, float, float, float, float]:
    """g ~ c + exp(-sigma t')(A cos w t' + B sin w t'), t' = t - t[0].

    Returns (f, f_stderr, zeta, zeta_stderr, amplitude, rms, snr) with f =
    sqrt(w^2 + sigma^2)/(2 pi), zeta = sigma / (2 pi f)."""
    from scipy.optimize import least_squares  # type: ignore[import-untyped]

    tt = np.asarray(t, dtype=np.float64)
    tt = tt - tt[0]
    g = np.asarray(g, dtype=np.float64)
    n = tt.size
    ts = float(np.median(np.diff(tt)))
    # Initial frequency: windowed, zero-padded FFT peak, parabolic interpolation.
    x = (g - g.mean()) * np.hanning(n)
    nfft = 1 << int(math.ceil(math.log2(16 * n)))
    spec = np.abs(np.fft.rfft(x, nfft))
    freqs = np.fft.rfftfreq(nfft, ts)
    lo = max(1, int(np.searchsorted(freqs, 2.0 / (n * ts))))
    k = lo + int(np.argmax(spec[lo:]))
    if 0 < k < spec.size - 1:
        a_, b_, c_ = spec[k - 1], spec[k], spec[k + 1]
        den = a_ - 2 * b_ + c_
        k_f = k + (0.5 * (a_ - c_) / den if den != 0 else 0.0)
    else:
        k_f = float(k)
    w0 = 2 * math.pi * k_f * (freqs[1] - freqs[0])
    half = n // 2
    r1 = float(np.std(g[:half]))
    r2 = float(np.std(g[half:]))
    s0 = max(math.log(r1 / r2) / (tt[half] - tt[0]), 1e-4 * w0) if r2 > 0 and r1 > r2 else 1e-3 * w0

    def basis(sig: float, w: float) -> FloatArray:
        e = np.exp(-sig * tt)
        return np.column_stack([np.ones(n), e * np.cos(w * tt), e * np.sin(w * tt)])

    def vp(z: FloatArray) -> FloatArray:
        sig, w = s0 * math.exp(z[0]), w0 * (1 + 0.1 * z[1])
        X = basis(sig, w)
        return g - X @ lstsq(X, g)

    z = least_squares(vp, np.zeros(2), method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12).x
    r = vp(z)
    sig, w = s0 * math.exp(z[0]), w0 * (1 + 0.1 * z[1])
    X = basis(sig, w)
    c0, A, B = lstsq(X, g)
    e = np.exp(-sig * tt)
    osc = e * (A * np.cos(w * tt) + B * np.sin(w * tt))
    J = np.column_stack(
        [X, -tt * osc, tt * e * (-A * np.sin(w * tt) + B * np.cos(w * tt))]
    )  # d model / d (c, A, B, sigma, w)
    ssr = float(r @ r)
    cov = covariance(J, ssr)[3:, 3:]
    wn = math.hypot(w, sig)
    f = wn / (2 * math.pi)
    zeta = sig / wn
    jf = np.array([sig, w]) / wn / (2 * math.pi)
    jz = np.array([w * w, -sig * w]) / wn**3
    rms = math.sqrt(ssr / n)
    amp = math.hypot(A, B)
    return (
        f,
        float(math.sqrt(jf @ cov @ jf)),
        zeta,
        float(math.sqrt(jz @ cov @ jz)),
        amp,
        rms,
        amp / max(rms, 1e-300),
    )


def decay_windows(
    log: Log,
    *,
    l: float,
    delay: int,
    settle: float = 1.0,
    min_decay: float = 2.0,
    hold_tol: float = 1e-9,
    x_tol: float = 2e-3,
) -> list[tuple[int, int, int]]:
    """Row ranges [i0, i1) of free decays and their segment id: both commands
    within ``hold_tol`` of 0, the measurement delay and ``settle`` s dropped,
    at least ``min_decay`` s left, the measured cage height within ``x_tol``."""
    ts = log.ts
    seg = log.segment if log.segment is not None else np.zeros(len(log), dtype=np.int64)
    rest = (np.abs(log.v_S) <= hold_tol) & (np.abs(log.v_K) <= hold_tol)
    out = []
    n_settle = int(round(settle / ts))
    n_min = int(round(min_decay / ts))
    for a, b in runs(log, ts):
        i = a
        while i < b:
            if not rest[i]:
                i += 1
                continue
            j = i
            while j < b and rest[j] and seg[j] == seg[i]:
                j += 1
            i0, i1 = i + delay + n_settle, min(j + delay, b)
            if i1 - i0 >= n_min and np.ptp(log.x_K[i0:i1]) <= x_tol:
                out.append((i0, i1, int(seg[i])))
            i = j
    return out


def modal_estimates(
    log: Log, *, l: float, delay: int, min_snr: float = 20.0, **window_kw: Any
) -> tuple[list[ModalEstimate], list[str]]:
    """Damped-sinusoid fits on every free-decay window. Returns the estimates
    and notes on windows that were skipped (not excited: amplitude below
    ``min_snr`` times the residual)."""
    est, notes = [], []
    for i0, i1, s in decay_windows(log, l=l, delay=delay, **window_kw):
        t, g = log.t[i0:i1], log.v_1_gauge[i0:i1]
        kappa = float(np.clip(np.mean(log.x_K[i0:i1]) / l, 0.0, 1.0))
        if np.ptp(g) == 0.0:
            notes.append(f"window {t[0]:.2f}-{t[-1]:.2f} s (kappa {kappa:.3f}): gauge constant")
            continue
        f, sf, z, sz, amp, rms, snr = fit_damped_sinusoid(t, g)
        if snr < min_snr or not (z > 0 and math.isfinite(f)):
            notes.append(
                f"window {t[0]:.2f}-{t[-1]:.2f} s (kappa {kappa:.3f}): not excited "
                f"(amplitude {amp:.2g} m, {snr:.1f} x the residual)"
            )
            continue
        est.append(ModalEstimate(kappa, f, sf, z, sz, float(t[0]), float(t[-1]), amp, rms, s))
    return est, notes
