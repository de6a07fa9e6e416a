"""Baseline 5: input shaping -- a ZVD shaper with P position control (industrial).

The ZVD shaper (zero vibration and derivative) for a mode with natural
frequency omega = 2 pi f and damping ratio zeta has three impulses

    A = [1, 2K, K^2] / (1 + K)^2,   t = [0, T_d/2, T_d],
    K = exp(-zeta pi / sqrt(1 - zeta^2)),   T_d = 2 pi / (omega sqrt(1 - zeta^2)).

Here f and zeta are the design model's first mode at the *measured* kappa
(``rf.model.first_mode`` of the controller's ``Params``, tabulated on a grid of
101 kappa values and interpolated). The planned reference is shaped,

    y_ref(t) = sum_i A_i y_Kd(t - t_i),    v_ref(t) = sum_i A_i y_Kd'(t - t_i),

and the carriage follows it with proportional position control and velocity
feedforward, v_S = v_ref(t_k) + K_p (y_ref(t_m) - y_S,meas), where the position
error compares the measurement with the shaped reference at the time t_m the
measurement was taken (a timestamp-aligned error; a one-sample delay otherwise
costs K_p v t_s of command). No model of the beam is used besides f and zeta;
the shaper lengthens every move by T_d (about 0.3-0.4 s), which shows in e_y
against the unshaped y_Kd.
"""

from __future__ import annotations

import math

import numpy as np

from rackfeeder import model
from rackfeeder._rackfeeder import Measurement, Params
from rackfeeder.baselines.common import (
    V_MAX,
    FloatArray,
    Reference,
    clamp,
    kappa_grid,
    vertical_command,
)


def zvd_shaper(f: float, zeta: float) -> tuple[FloatArray, FloatArray]:
    """ZVD impulses for a mode of ``f`` [Hz] and damping ratio ``zeta``: (A, t [s])."""
    if not (f > 0.0 and math.isfinite(f)):
        raise ValueError(f"the mode frequency must be finite and > 0 Hz, got {f}")
    if not (0.0 <= zeta < 1.0):
        raise ValueError(f"the damping ratio must be in [0, 1), got {zeta}")
    s = math.sqrt(1.0 - zeta * zeta)
    k = math.exp(-zeta * math.pi / s)
    t_d = 1.0 / (f * s)
    amps = np.array([1.0, 2.0 * k, k * k]) / (1.0 + k) ** 2
    return amps, np.array([0.0, 0.5 * t_d, t_d])


def _hermite(ref: Reference, t: float) -> tuple[float, float]:
    """y_Kd and y_Kd' at time ``t`` by cubic Hermite interpolation of the samples
    (clamped to the first/last sample outside the reference)."""
    u = (t - ref.t[0]) / ref.ts
    n = len(ref.t)
    if u <= 0.0:
        return float(ref.y[0, 0]), float(ref.y[0, 1])
    if u >= n - 1:
        return float(ref.y[-1, 0]), float(ref.y[-1, 1])
    i = int(u)
    s = u - i
    h = ref.ts
    y0, d0 = ref.y[i, 0], ref.y[i, 1] * h
    y1, d1 = ref.y[i + 1, 0], ref.y[i + 1, 1] * h
    s2, s3 = s * s, s * s * s
    y = (
        (2 * s3 - 3 * s2 + 1) * y0
        + (s3 - 2 * s2 + s) * d0
        + (-2 * s3 + 3 * s2) * y1
        + (s3 - s2) * d1
    )
    dy = (
        (6 * s2 - 6 * s) * y0
        + (3 * s2 - 4 * s + 1) * d0
        + (-6 * s2 + 6 * s) * y1
        + (3 * s2 - 2 * s) * d1
    ) / h
    return float(y), float(dy)


class ZvdShaperP:
    """ZVD-shaped reference, P position control on the carriage, velocity feedforward."""

    name = "ZVD shaper + P"

    def __init__(self, p: Params, ref: Reference, *, K_p: float = 20.0, grid_points: int = 101):
        if not K_p > 0.0:
            raise ValueError(f"K_p must be > 0, got {K_p}")
        self.p = p
        self.ref = ref
        self.K_p = K_p
        self.grid = kappa_grid(grid_points)
        modes = np.array([model.first_mode(p, float(k)) for k in self.grid])
        self.f_grid = modes[:, 0]
        self.zeta_grid = modes[:, 1]
        self.y_ref: list[float] = []  # the shaped reference y_ref(t_k) of every cycle

    def shaper(self, kappa: float) -> tuple[FloatArray, FloatArray]:
        """The ZVD impulses at ``kappa`` (design model's first mode)."""
        f = float(np.interp(kappa, self.grid, self.f_grid))
        zeta = float(np.interp(kappa, self.grid, self.zeta_grid))
        return zvd_shaper(f, zeta)

    def shaped(self, t: float, kappa: float) -> tuple[float, float]:
        """(y_ref, v_ref) of the shaped reference at time ``t``."""
        amps, delays = self.shaper(kappa)
        y = v = 0.0
        for a, d in zip(amps, delays, strict=True):
            yi, vi = _hermite(self.ref, t - d)
            y += a * yi
            v += a * vi
        return y, v

    def command(self, k: int, meas: Measurement) -> tuple[float, float]:
        kk = min(k, self.ref.samples - 1)
        kappa = min(max(meas.x_K / self.p.l, 0.0), 1.0)
        t = self.ref.t[0] + k * self.ref.ts
        y_ref, v_ref = self.shaped(t, kappa)
        self.y_ref.append(y_ref)
        y_ref_m, _ = self.shaped(meas.t, kappa)
        v_S = v_ref + self.K_p * (y_ref_m - meas.y_S)
        v_K = vertical_command(self.ref, kk, meas.x_K, self.p.T_1x)
        return clamp(v_S, V_MAX[0]), clamp(v_K, V_MAX[1])
