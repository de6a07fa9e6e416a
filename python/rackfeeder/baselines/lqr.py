"""Baseline 4: gain-scheduled discrete LQR with the paper's feedforward.

Design (offline): at every kappa of a grid (21 points on [0, 1]) the design
model (13) of the controller's ``Params`` is discretised (ZOH by default,
``method="euler"`` for eq. 42) and the discrete algebraic Riccati equation is
solved for the weights

    Q = w_y c_y c_y^T + diag(q_S, q_v, q_Sd, q_vd),    R = r,

i.e. the cage position error y_K - y_Kd (43) is weighted most, the bending
deflection and both rates keep the first mode damped. Online, the gain is
interpolated linearly at the measured kappa and

    v_S = u_d(k) - K(kappa) (x_hat(k) - x_d(k)),

with u_d (48) and x_d (53) the same reference the MPC uses, and x_hat the
delay-compensated estimate of :class:`~rackfeeder.baselines.common.KalmanFilter`
(numpy, on the measured y_S and strain-gauge deflection).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rackfeeder import model
from rackfeeder._rackfeeder import Params
from rackfeeder.baselines.common import (
    V_MAX,
    EstimateFeedback,
    FloatArray,
    KalmanFilter,
    Reference,
    check_method,
    clamp,
    discrete_model,
    interp_grid,
    kappa_grid,
    lqr_gain,
)


@dataclass(frozen=True)
class LqrWeights:
    """LQR weights (SI units): see the module docs."""

    w_y: float = 1.0 / 1e-3**2  # 1 mm of cage error
    q_S: float = 0.0
    q_v: float = 1.0 / 2e-3**2  # 2 mm of bending deflection
    q_Sd: float = 0.0
    q_vd: float = 1.0 / 0.05**2  # 50 mm/s of deflection rate
    r: float = 1.0 / 0.05**2  # 50 mm/s of velocity correction

    def q(self, p: Params, kappa: float) -> FloatArray:
        c = model.state_space(p, kappa).C[0]
        return self.w_y * np.outer(c, c) + np.diag([self.q_S, self.q_v, self.q_Sd, self.q_vd])


@dataclass(frozen=True)
class LqrDesign:
    """Gains K (n, 4) and Riccati matrices P (n, 4, 4) on the kappa grid."""

    grid: FloatArray
    gains: FloatArray
    riccati: FloatArray
    a: FloatArray
    b: FloatArray
    method: str
    ts: float

    def gain(self, kappa: float) -> FloatArray:
        return interp_grid(self.grid, self.gains, kappa)

    def spectral_radii(self) -> FloatArray:
        """Spectral radius of A_d - b_d K at every grid point (< 1: stable)."""
        return np.array(
            [
                np.max(np.abs(np.linalg.eigvals(a - np.outer(b, k))))
                for a, b, k in zip(self.a, self.b, self.gains, strict=True)
            ]
        )


def design_lqr(
    p: Params,
    ts: float = 0.003,
    *,
    weights: LqrWeights | None = None,
    method: str = "zoh",
    grid: FloatArray | None = None,
) -> LqrDesign:
    """Solves the discrete LQR at every kappa of ``grid`` (default 21 points)."""
    check_method(method)
    weights = weights if weights is not None else LqrWeights()
    grid = kappa_grid() if grid is None else np.asarray(grid, dtype=float)
    gains, ps, al, bl = [], [], [], []
    for kappa in grid:
        a, b = discrete_model(p, float(kappa), ts, method)
        k, pr = lqr_gain(a, b, weights.q(p, float(kappa)), weights.r)
        gains.append(k)
        ps.append(pr)
        al.append(a)
        bl.append(b)
    return LqrDesign(grid, np.array(gains), np.array(ps), np.array(al), np.array(bl), method, ts)


class GainScheduledLqr(EstimateFeedback):
    """u = u_d - K(kappa)(x_hat - x_d) with a delay-compensated Kalman estimate."""

    name = "gain-scheduled LQR + KF"

    def __init__(
        self,
        p: Params,
        ref: Reference,
        *,
        design: LqrDesign | None = None,
        observer: KalmanFilter | None = None,
        y_S0: float = 0.0,
    ) -> None:
        super().__init__(p, ref, observer, y_S0)
        self.design = design if design is not None else design_lqr(p, ref.ts)

    def carriage(self, kk: int, kappa: float, x_hat: FloatArray) -> float:
        v_S = self.ref.u_d[kk] - float(self.design.gain(kappa) @ (x_hat - self.ref.x_d[kk]))
        return clamp(v_S, V_MAX[0])
