"""Pieces shared by the Python baseline controllers of ``rackfeeder compare``.

- :class:`Reference`: per sample the planned kappa, the feedforward input u_d (48)
  and the desired state x_d (53) of the design model at the *planned* kappa --
  the same reference the Rust controller precomputes (``rf-control``'s
  ``Reference``), extended by one horizon holding the final rest value.
- :func:`vertical_command`: the cage axis, eq. (16), used by every baseline.
- :class:`KalmanFilter`: a kappa-scheduled steady-state Kalman filter on the
  4-state design model [y_S, v_1, y_S', v_1'] with the measured carriage position
  and strain-gauge deflection, and delay compensation (the estimate is propagated
  over the measurement delay with the inputs already applied).
- :func:`lqr_gain`, :func:`kalman_gain`: discrete Riccati designs (scipy).

Every controller has ``command(k, meas) -> (v_S, v_K)``: ``k`` the sample index
on the trajectory's grid, ``meas`` the latest :class:`rackfeeder.Measurement`
(possibly delayed; its ``t`` says when it was taken). SI units throughout.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rackfeeder import model
from rackfeeder._rackfeeder import Measurement, Params
from rackfeeder.trajectory import Trajectory

FloatArray = npt.NDArray[np.float64]

#: Velocity limits of the Rust controller's default ``ControllerConfig.v_max``
#: (|v_S|, |v_K|) [m/s]; every baseline clamps its commands to them.
V_MAX: tuple[float, float] = (3.0, 2.5)
#: Proportional gain K_R of the vertical axis (16) [1/s] (the Rust default).
K_R: float = 20.0
#: Measurement matrix of [y_S, v_1_gauge] on the state [y_S, v_1, y_S', v_1'].
C_MEAS: FloatArray = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])


def kappa_grid(n: int = 21) -> FloatArray:
    """``n`` equidistant cage heights kappa in [0, 1] (the scheduling grid)."""
    if n < 2:
        raise ValueError(f"a kappa grid needs at least 2 points, got {n}")
    return np.linspace(0.0, 1.0, n)


def interp_grid(grid: FloatArray, values: FloatArray, kappa: float) -> FloatArray:
    """Linear interpolation of ``values[i]`` (any shape) over ``grid`` at ``kappa``."""
    kappa = min(max(kappa, grid[0]), grid[-1])
    i = int(np.searchsorted(grid, kappa, side="right")) - 1
    i = min(max(i, 0), len(grid) - 2)
    w = (kappa - grid[i]) / (grid[i + 1] - grid[i])
    return (1.0 - w) * values[i] + w * values[i + 1]


def discrete_model(
    p: Params, kappa: float, ts: float, method: str
) -> tuple[FloatArray, FloatArray]:
    """The discretised design model (13) at ``kappa``: (A_d (4,4), b_d (4,))."""
    ss = model.state_space(p, kappa)
    return model.discretize(ss.A, ss.B[:, 0], ts, method=method)


def check_method(method: str) -> None:
    """ValueError unless ``method`` names a discretisation: "euler" (42) or "zoh"."""
    if method not in ("euler", "zoh"):
        raise ValueError(f'method must be "euler" or "zoh", got {method!r}')


def lqr_gain(
    a: FloatArray, b: FloatArray, q: FloatArray, r: float
) -> tuple[FloatArray, FloatArray]:
    """Discrete infinite-horizon LQR: u = -k x; returns (k (4,), P (4,4))."""
    from scipy.linalg import solve_discrete_are  # type: ignore[import-untyped]

    bm = b.reshape(-1, 1)
    p = solve_discrete_are(a, bm, q, np.array([[r]]))
    k = np.linalg.solve(r + bm.T @ p @ bm, bm.T @ p @ a).ravel()
    return k, p


def kalman_gain(a: FloatArray, c: FloatArray, qw: FloatArray, rv: FloatArray) -> FloatArray:
    """Steady-state Kalman gain of the filtered (measurement-update) form, (4, 2)."""
    from scipy.linalg import solve_discrete_are  # type: ignore[import-untyped]

    p = solve_discrete_are(a.T, c.T, qw, rv)  # a-priori covariance
    return p @ c.T @ np.linalg.inv(c @ p @ c.T + rv)


@dataclass(frozen=True)
class Reference:
    """The precomputed reference of ``traj`` for the design parameters ``p``.

    Arrays have ``len(traj) + horizon + 1`` samples (the tail holds the final
    rest value): ``y`` (y_Kd and derivatives 1..5), ``x`` (x_Kd, 1st, 2nd
    derivative), ``kappa`` (planned), ``u_d`` [m/s], ``x_d`` (n, 4).
    """

    t: FloatArray
    y: FloatArray
    x: FloatArray
    kappa: FloatArray
    u_d: FloatArray
    x_d: FloatArray
    samples: int
    ts: float

    @staticmethod
    def build(traj: Trajectory, p: Params, horizon: int = 35) -> Reference:
        n = len(traj)
        idx = np.minimum(np.arange(n + horizon + 1), n - 1)
        y = np.asarray(traj.y, dtype=float)[idx]
        x = np.asarray(traj.x, dtype=float)[idx]
        kappa = x[:, 0] / p.l
        if np.any((kappa < 0.0) | (kappa > 1.0)):
            raise ValueError("the planned cage height leaves the beam (kappa outside [0, 1])")
        u_d = np.empty(len(idx))
        x_d = np.empty((len(idx), 4))
        for i in range(len(idx)):
            xd, ud, _ = model.desired_state(p, float(kappa[i]), y[i])
            x_d[i] = xd
            u_d[i] = ud
        t = traj.t[0] + traj.ts * np.arange(len(idx))
        return Reference(t, y, x, kappa, u_d, x_d, n, traj.ts)


def vertical_command(ref: Reference, k: int, x_K_meas: float, T_1x: float) -> float:
    """Cage velocity command, eq. (16): K_R (x_Kd - x_K) + x_Kd' + T_1x x_Kd''."""
    xr = ref.x[k]
    return K_R * (xr[0] - x_K_meas) + xr[1] + T_1x * xr[2]


def clamp(v: float, limit: float) -> float:
    """``v`` limited to [-limit, limit]."""
    return min(max(v, -limit), limit)


class KalmanFilter:
    """kappa-scheduled steady-state Kalman filter with delay compensation (numpy).

    Model: the ZOH-discretised design model (13) of the controller's ``Params``
    at the measured kappa (gains and matrices interpolated on a kappa grid);
    measurements z = [y_S, v_1_gauge] with the rig's noise (position 5 um
    + 10 um quantisation = 5.8 um rms, gauge 20 um); process noise on the two
    accelerations (``sigma_acc`` [m/s^2] for y_S'', ``sigma_bend`` [m/s^2] for
    v_1''), which absorbs the model mismatch. ``sigma_bend`` is deliberately
    small (1 mm/s^2): the gauge also sees the 2nd and 3rd bending modes
    (phi_2''(0), phi_3''(0) != 0, up to half of the reading in a transient), and
    a fast filter on it passes them into the state feedback -- with
    sigma_bend >= 0.02 m/s^2 the LQR loop is unstable on the N = 3 plant
    (spillover; see docs/comparison.md).

    The filter runs at the time the measurement was taken (``meas.t``); the
    present state is then predicted over the delay with the commands already
    applied (kept in a short buffer). :meth:`update` returns the estimate of
    the state at the present sample and must be told the command applied
    afterwards via :meth:`applied`.
    """

    def __init__(
        self,
        p: Params,
        ts: float,
        *,
        sigma_acc: float = 2.0,
        sigma_bend: float = 1e-3,
        sigma_pos: float = 5.8e-6,
        sigma_gauge: float = 20e-6,
        grid: FloatArray | None = None,
        t0: float = 0.0,
        x0: FloatArray | None = None,
    ) -> None:
        self.ts = ts
        self.t0 = t0
        self.grid = kappa_grid() if grid is None else np.asarray(grid, dtype=float)
        g = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]) * ts
        qw = g @ np.diag([sigma_acc**2, sigma_bend**2]) @ g.T / ts
        rv = np.diag([sigma_pos**2, sigma_gauge**2])
        a_list, b_list, l_list = [], [], []
        for kappa in self.grid:
            a, b = discrete_model(p, float(kappa), ts, "zoh")
            a_list.append(a)
            b_list.append(b)
            l_list.append(kalman_gain(a, C_MEAS, qw, rv))
        self.a_grid = np.array(a_list)
        self.b_grid = np.array(b_list)
        self.l_grid = np.array(l_list)
        self.x = np.zeros(4) if x0 is None else np.array(x0, dtype=float)  # a priori at j
        self.j = 0  # sample index the a-priori estimate self.x refers to
        self.inputs: deque[float] = deque(maxlen=64)  # u_j, u_{j+1}, ... applied since j
        self.last_meas_t = -np.inf

    def update(self, k: int, meas: Measurement, kappa: float) -> FloatArray:
        """The estimate of the state at sample ``k`` (present) from ``meas``."""
        a = interp_grid(self.grid, self.a_grid, kappa)
        b = interp_grid(self.grid, self.b_grid, kappa)
        if meas.t > self.last_meas_t:
            self.last_meas_t = meas.t
            j = int(round((meas.t - self.t0) / self.ts))
            # Predict the a-priori estimate up to the measurement's sample j.
            while self.j < j and self.inputs:
                self.x = a @ self.x + b * self.inputs.popleft()
                self.j += 1
            if self.j == j:
                lg = interp_grid(self.grid, self.l_grid, kappa)
                z = np.array([meas.y_S, meas.v_1_gauge])
                xf = self.x + lg @ (z - C_MEAS @ self.x)
                # a priori at j+1 once u_j is known: keep the filtered one at j.
                self.x = xf
        # Delay compensation: propagate over the inputs applied since j.
        x = self.x.copy()
        for u in self.inputs:
            x = a @ x + b * u
        if self.j + len(self.inputs) != k:
            raise RuntimeError(
                f"Kalman filter out of step: estimate at sample {self.j} plus "
                f"{len(self.inputs)} inputs is not the present sample {k}"
            )
        return x

    def applied(self, u: float) -> None:
        """Records the carriage command applied after the last :meth:`update`."""
        self.inputs.append(u)


class EstimateFeedback:
    """A baseline commanding v_S from the delay-compensated estimate x_hat of a
    :class:`KalmanFilter` (``observer``, default one started at rest at
    ``y_S0``) and v_K by the feedforward of eq. (16); a subclass gives
    :meth:`carriage`, the v_S of one sample."""

    def __init__(
        self, p: Params, ref: Reference, observer: KalmanFilter | None, y_S0: float
    ) -> None:
        self.p = p
        self.ref = ref
        self.kf = (
            observer
            if observer is not None
            else KalmanFilter(p, ref.ts, x0=np.array([y_S0, 0.0, 0.0, 0.0]))
        )

    def carriage(self, kk: int, kappa: float, x_hat: FloatArray) -> float:
        """v_S [m/s] within |v_S| <= V_MAX[0] at sample ``kk`` of the reference."""
        raise NotImplementedError

    def command(self, k: int, meas: Measurement) -> tuple[float, float]:
        kk = min(k, self.ref.samples - 1)
        kappa = min(max(meas.x_K / self.p.l, 0.0), 1.0)
        x_hat = self.kf.update(k, meas, kappa)
        v_S = self.carriage(kk, kappa, x_hat)
        self.kf.applied(v_S)
        v_K = vertical_command(self.ref, kk, meas.x_K, self.p.T_1x)
        return v_S, clamp(v_K, V_MAX[1])
