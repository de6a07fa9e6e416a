"""Baseline 6: QP-based MPC with hard input bounds, solved by OSQP.

The tool a Python user would reach for: a condensed quadratic program over the
same horizon M = 35 on the Euler-discretised design model (42),

    min_U  sum_{i=1}^{M-1} |x_i - x_d(k+i)|_Q^2 + |x_M - x_d(k+M)|_P^2
           + r sum_{i=0}^{M-1} (u_i - u_d(k+i))^2
    s.t.   x_{i+1} = A(kappa) x_i + b(kappa) u_i,  x_0 = x_hat(k),
           -u_max <= u_i <= u_max                 (hard, |v_S| <= 2.5 m/s),

with Q, r the LQR weights of baseline 4 and P the Riccati matrix of the Euler
model (so without active bounds and with a consistent reference it is the
infinite-horizon LQR). Condensed: X = Phi x_0 + Gamma U, so the QP has the M
inputs as its only variables, P_qp = Gamma^T Qbar Gamma + r I and
q_qp = Gamma^T Qbar (Phi x_0 - X_d) - r U_d (scaled by 1/r). kappa is frozen
over the horizon at the measured value (as in the paper); the matrices are
precomputed on a grid of 101 kappa values and the nearest one is used -- the
QP's Hessian is updated (and OSQP refactorises) only when that grid point
changes. Warm start: the previous solution shifted by one sample (``method="zoh"``: the ZOH model
instead of Euler). The state is
the delay-compensated numpy Kalman estimate (as for the LQR). The applied
v_S = u_0 is clipped to the bound (OSQP meets it to its tolerance only).
"""

from __future__ import annotations

import time

import numpy as np

from rackfeeder._rackfeeder import Params
from rackfeeder.baselines import common
from rackfeeder.baselines.common import V_MAX, FloatArray
from rackfeeder.baselines.lqr import LqrWeights, design_lqr


def _import_osqp():  # type: ignore[no-untyped-def]
    try:
        import osqp  # type: ignore[import-untyped]
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "the QP-MPC baseline needs OSQP: pip install osqp (or rackfeeder[compare])"
        ) from e
    return osqp


def condensed(a: FloatArray, b: FloatArray, m: int) -> tuple[FloatArray, FloatArray]:
    """Prediction matrices of x_{1..M} = Phi x_0 + Gamma U: Phi (4M, 4), Gamma (4M, M)."""
    n = a.shape[0]
    phi = np.zeros((n * m, n))
    gamma = np.zeros((n * m, m))
    ap = np.eye(n)
    col = b.copy()  # A^i b
    cols = []
    for i in range(m):
        ap = a @ ap
        phi[n * i : n * (i + 1)] = ap
        cols.append(col)
        col = a @ col
    for i in range(m):  # x_{i+1} = ... + sum_j A^{i-j} b u_j
        for j in range(i + 1):
            gamma[n * i : n * (i + 1), j] = cols[i - j]
    return phi, gamma


class OsqpMpc(common.EstimateFeedback):
    """Condensed QP-MPC with hard bounds |v_S| <= ``u_max`` (OSQP, warm-started)."""

    name = "QP-MPC (OSQP)"

    def __init__(
        self,
        p: Params,
        ref: common.Reference,
        *,
        horizon: int = 35,
        u_max: float = 2.5,
        weights: LqrWeights | None = None,
        grid_points: int = 101,
        observer: common.KalmanFilter | None = None,
        y_S0: float = 0.0,
        eps: float = 1e-7,
        max_iter: int = 4000,
        method: str = "euler",
    ) -> None:
        osqp = _import_osqp()
        from scipy import sparse  # type: ignore[import-untyped]

        common.check_method(method)
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        if not 0.0 < u_max <= V_MAX[0]:
            raise ValueError(f"u_max must be in (0, {V_MAX[0]}] m/s, got {u_max}")
        if len(ref.t) < ref.samples + horizon:
            raise ValueError("the reference is shorter than the trajectory plus one horizon")
        super().__init__(p, ref, observer, y_S0)
        self.m, self.u_max = horizon, u_max
        w = weights if weights is not None else LqrWeights()
        self.r = w.r
        # The models and terminal weights P: the LQR design on the QP's grid.
        design = design_lqr(
            p, ref.ts, weights=w, method=method, grid=common.kappa_grid(grid_points)
        )
        self.grid = design.grid
        m, n = horizon, 4
        self.h_grid, self.f_x0, self.f_xd = [], [], []
        for kappa, a, b, p_term in zip(self.grid, design.a, design.b, design.riccati, strict=True):
            qbar = np.kron(np.eye(m), w.q(p, float(kappa)))
            qbar[-n:, -n:] = p_term
            phi, gamma = condensed(a, b, m)
            gq = gamma.T @ qbar / w.r
            self.h_grid.append(gq @ gamma + np.eye(m))
            self.f_x0.append(gq @ phi)
            self.f_xd.append(gq)
        # CSC upper triangle of a dense matrix: column-major order of (row <= col).
        cols = [(i, j) for j in range(m) for i in range(j + 1)]
        self._csc_rows = np.array([c[0] for c in cols])
        self._csc_cols = np.array([c[1] for c in cols])
        self.i_grid = len(self.grid) // 2
        indptr = np.concatenate([[0], np.cumsum(np.arange(1, m + 1))])
        h0 = sparse.csc_matrix(
            (self._hessian_csc_data(self.h_grid[self.i_grid]), self._csc_rows, indptr),
            shape=(m, m),
        )
        self.solver = osqp.OSQP()
        self.solver.setup(
            P=h0,
            q=np.zeros(m),
            A=sparse.identity(m, format="csc"),
            l=-u_max * np.ones(m),
            u=u_max * np.ones(m),
            warm_starting=True,
            polishing=False,
            eps_abs=eps,
            eps_rel=eps,
            max_iter=max_iter,
            verbose=False,
        )
        self.u_prev = np.clip(ref.u_d[:m].copy(), -u_max, u_max)
        self.solve_ns: list[int] = []
        self.iterations: list[int] = []
        self.failures = 0
        self.refactorisations = 0

    def _hessian_csc_data(self, h: FloatArray) -> FloatArray:
        return h[self._csc_rows, self._csc_cols]

    def carriage(self, kk: int, kappa: float, x_hat: FloatArray) -> float:
        i = int(round(kappa * (len(self.grid) - 1)))
        if i != self.i_grid:
            self.solver.update(Px=self._hessian_csc_data(self.h_grid[i]))
            self.i_grid = i
            self.refactorisations += 1
        m = self.m
        xd = self.ref.x_d[kk + 1 : kk + m + 1].ravel()
        ud = self.ref.u_d[kk : kk + m]
        q = self.f_x0[i] @ x_hat - self.f_xd[i] @ xd - ud
        self.solver.update(q=q)
        self.solver.warm_start(x=self.u_prev)
        t0 = time.perf_counter_ns()
        res = self.solver.solve(raise_error=False)
        self.solve_ns.append(time.perf_counter_ns() - t0)
        self.iterations.append(int(res.info.iter))
        if res.info.status_val not in (1, 2) or res.x is None or not np.all(np.isfinite(res.x)):
            # not solved (or only to reduced accuracy): fall back on the shifted last plan
            self.failures += 1
            u = self.u_prev.copy()
        else:
            u = np.asarray(res.x, dtype=float)
        u = np.clip(u, -self.u_max, self.u_max)
        self.u_prev = np.concatenate([u[1:], u[-1:]])
        return float(u[0])
