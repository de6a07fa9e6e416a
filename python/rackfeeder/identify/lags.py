"""1. The drive lags T_1y, T_1x (eq. 9 and 14) from the commanded velocities and
the measured positions, see the package docs."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rackfeeder.identify.errors import LogError, NotIdentifiableError
from rackfeeder.identify.log import FloatArray, Log, runs
from rackfeeder.identify.numerics import covariance, lstsq

LAG_PARAMS = {"T_1y": ("v_S", "y_S", "carriage"), "T_1x": ("v_K", "x_K", "cage")}


@dataclass(frozen=True)
class LagFit:
    """The fit of one drive lag (eq. 9 or 14)."""

    name: str  # "T_1y" or "T_1x"
    T: float  # [s]
    stderr: float  # [s]
    delay: int  # measurement delay used [samples]
    delay_source: str  # "given", "t_meas" or "estimated"
    rms: float  # rms residual [m]
    n: int  # samples used
    residual: FloatArray  # measured - model [m], rows with a delayed sample
    ssr_by_delay: dict[int, float] = field(default_factory=dict)


def _first_order(u: FloatArray, a: float) -> FloatArray:
    """w_0 = 0, w_{k+1} = a w_k + u_k for k < n - 1 (n values).

    Vectorised in blocks of L samples: inside a block w = a^j cumsum(a^-m u_m)
    (L chosen so that a^-L stays below e^300), a scalar recurrence between
    blocks. No BLAS, so it does not suffer from oversubscribed threads."""
    n = u.size
    x = np.asarray(u[:-1], dtype=np.float64)
    if x.size == 0:
        return np.zeros(n)
    if not a > 0.0:
        return np.concatenate([[0.0], x])
    rate = -math.log(a) if a > 0 else math.inf
    L = int(max(1, min(512, 300.0 / rate))) if rate > 0 else 512
    nb = -(-x.size // L)
    flat = np.zeros(nb * L)
    flat[: x.size] = x
    X = flat.reshape(nb, L)
    j = np.arange(L, dtype=np.float64)
    with np.errstate(under="ignore", over="ignore"):
        up = np.exp(rate * j)  # a^-m
        down = np.exp(-rate * j)  # a^j
        local = np.cumsum(X * up, axis=1) * down  # zero-state inside each block
        a_next = a * down  # a^(j + 1)
    a_block = a * down[-1]
    start = np.zeros(nb)
    for i in range(1, nb):
        start[i] = local[i - 1, -1] + a_block * start[i - 1]
    w = np.empty(nb * L + 1)
    w[0] = 0.0
    w[1:] = (local + start[:, None] * a_next[None, :]).ravel()
    return w[:n]


def _lag_forced(u: FloatArray, T: float, ts: float) -> tuple[FloatArray, FloatArray]:
    """Zero-state position response y_k (k = 0..n-1) to ZOH commands u, and the
    free response h_k to a unit initial velocity."""
    a = math.exp(-ts / T)
    b = 1.0 - a
    w = _first_order(b * u, a)
    inc = ts * u[:-1] + T * b * (w[:-1] - u[:-1])
    y = np.concatenate([[0.0], np.cumsum(inc)])
    with np.errstate(under="ignore"):
        h = T * -np.expm1(-(ts / T) * np.arange(u.size, dtype=np.float64))
    return y, h


class _LagProblem:
    def __init__(
        self, u: FloatArray, y: FloatArray, runs: list[tuple[int, int]], delay: int, ts: float
    ) -> None:
        self.u, self.y, self.ts, self.d = u, y, ts, delay
        self.runs = [(a, b) for a, b in runs if b - a > delay + 3]
        self.n = sum(b - a - delay for a, b in self.runs)

    def model(self, T: float, lin: list[FloatArray] | None = None) -> tuple[FloatArray, Any]:
        """Residuals (measured - model); the linear initial conditions are
        solved for unless given. Returns (residual, [(y0, w0) per run])."""
        d, res, sol = self.d, [], []
        for j, (a, b) in enumerate(self.runs):
            s, h = _lag_forced(self.u[a:b], T, self.ts)
            m = b - a - d
            ym = self.y[a + d : b] - s[:m]
            X = np.column_stack([np.ones(m), h[:m]])
            c = lstsq(X, ym) if lin is None else lin[j]
            sol.append(c)
            res.append(ym - X @ c)
        return np.concatenate(res), sol

    def ssr(self, T: float) -> float:
        r, _ = self.model(T)
        return float(np.einsum("i,i->", r, r))

    def ssr_log(self, lt: float) -> float:
        """:meth:`ssr` at T = exp(lt): the search runs in ln T."""
        return self.ssr(math.exp(lt))


def fit_lag(
    log: Log,
    name: str,
    *,
    delay: int | None = None,
    max_delay: int = 5,
    max_rel_stderr: float = 0.25,
) -> LagFit:
    """Fit T_1y (``name="T_1y"``) or T_1x to the log, see the module doc."""
    # Imported here: scipy.optimize costs ~0.3 s, which `import rackfeeder` need not pay.
    from scipy.optimize import minimize_scalar  # type: ignore[import-untyped]

    cmd, pos, what = LAG_PARAMS[name]
    u = np.asarray(log[cmd], dtype=np.float64)
    y = np.asarray(log[pos], dtype=np.float64)
    ts = log.ts
    segs = runs(log, ts)
    if np.ptp(u) == 0.0:
        raise NotIdentifiableError([name], f"the {what} velocity command {cmd} is constant")
    delay, source = delay_from(log, ts, delay)
    lo, hi = math.log(ts / 20), math.log(10.0)
    candidates = [delay] if delay is not None else list(range(max_delay + 1))
    best: tuple[float, int, float] | None = None
    ssr_by_delay = {}
    for d in candidates:
        prob = _LagProblem(u, y, segs, d, ts)
        if prob.n < 20:
            raise LogError(f"log too short for {name}: {prob.n} usable rows")
        grid = np.linspace(lo, hi, 41)
        vals = [prob.ssr(math.exp(g)) for g in grid]
        i = int(np.argmin(vals))
        a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
        opt = minimize_scalar(
            prob.ssr_log,
            bounds=(float(a), float(b)),
            method="bounded",
            options={"xatol": 1e-6},
        )
        lt = float(opt.x)
        s = prob.ssr(math.exp(lt))
        ssr_by_delay[d] = s
        if best is None or s < best[0]:
            best = (s, d, lt)
    assert best is not None
    ssr, d, lt = best
    if source == "none":
        source = "estimated"
    T = math.exp(lt)
    prob = _LagProblem(u, y, segs, d, ts)
    r, lin = prob.model(T)
    # Full Jacobian of the model in (T, y0_j, w0_j) for the covariance.
    hT = 1e-5 * T
    dT = -(prob.model(T + hT, lin)[0] - prob.model(T - hT, lin)[0]) / (2 * hT)
    cols = [dT]
    off = 0
    for a, b in prob.runs:
        m = b - a - d
        _, h = _lag_forced(u[a:b], T, ts)
        c1, c2 = np.zeros(prob.n), np.zeros(prob.n)
        c1[off : off + m], c2[off : off + m] = 1.0, h[:m]
        cols += [c1, c2]
        off += m
    J = np.column_stack(cols)
    se = float(math.sqrt(covariance(J, ssr)[0, 0]))
    if lt <= lo + 0.05 or lt >= hi - 0.05 or not se < max_rel_stderr * T:
        raise NotIdentifiableError(
            [name],
            f"the {what} lag fit is ill-determined (T = {T:.4g} s +- {se:.2g} s); "
            f"excite {cmd} with steps or a chirp",
        )
    return LagFit(name, T, se, d, source, float(math.sqrt(ssr / prob.n)), prob.n, r, ssr_by_delay)


def delay_from(log: Log, ts: float, delay: int | None) -> tuple[int | None, str]:
    if delay is not None:
        if delay < 0 or int(delay) != delay:
            raise ValueError(f"delay must be a non-negative integer, got {delay}")
        return int(delay), "given"
    if log.t_meas is not None:
        lag = np.round((log.t - log.t_meas) / ts)
        d = int(np.max(lag))
        if d < 0:
            raise LogError("t_meas is later than t: the measurement delay cannot be negative")
        return d, "t_meas"
    return None, "none"
