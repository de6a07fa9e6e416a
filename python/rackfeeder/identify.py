"""Parameter identification from experiment logs (drive lags, first bending mode).

>>> import rackfeeder as rf
>>> p = rf.Params.lab_rig()
>>> plant = rf.Plant(p, sensors=rf.SensorConfig(seed=1))
>>> log = rf.experiments.run(plant, rf.experiments.standard_design(p))
>>> fit = rf.identify.fit(log, nominal=p, free=["T_1y", "T_1x", "E", "k_d", "m_K"])
>>> abs(fit.params.m_K / p.m_K - 1) < 0.05
True

Three least-squares problems, each with its covariance from the Jacobian:

1. Drive lags (eq. 9 and 14). The commands are held over a sample (ZOH), so
   T_1 w' + w = u integrates exactly to w_{k+1} = a w_k + (1 - a) u_k,
   y_{k+1} = y_k + t_s u_k + T_1 (1 - a)(w_k - u_k), a = exp(-t_s / T_1). The
   measured positions y_S (x_K) are fitted against this response to the
   logged commands v_S (v_K), delayed by ``delay`` samples, with an initial
   position and velocity per contiguous run (linear, eliminated by variable
   projection; T_1 by a log-grid plus golden-section search).
2. First bending mode per cage height. Free-decay windows (v_S = v_K = 0 held
   for at least ``min_decay`` s, the first ``settle`` s dropped so that the
   higher, more damped modes have decayed and the carriage has stopped) are
   fitted with c + exp(-sigma t)(A cos w_d t + B sin w_d t) on the gauge
   signal. f_1 = sqrt(w_d^2 + sigma^2) / (2 pi), zeta = sigma / (2 pi f_1),
   i.e. |lambda| and -Re(lambda)/|lambda| of the mode's eigenvalue.
3. Structural parameters (default E, k_d, m_K) from the kappa-dependence of
   (f_1, zeta), weighted by their standard errors, through the truth plant's
   own model: the clamped-carriage pencil (M_qq(kappa), D, K(kappa)) of
   :class:`rackfeeder.Plant` with ``modes`` Ritz functions (energy-consistent
   m22, *not* the printed eq. (5) of the design model; see
   docs/truth-plant.md), see :func:`modal_model`.

Errors are :class:`IdentificationError` (a ValueError): :class:`LogError` for
missing columns, non-finite values and too-short logs,
:class:`NotIdentifiableError` (with ``.parameters``) when the log does not
excite a free parameter enough.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from rackfeeder._csvio import read_table
from rackfeeder._rackfeeder import ParameterError, Params, Plant
from rackfeeder.sensors import SensorConfig

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

REQUIRED_COLUMNS = ("t", "v_S", "v_K", "y_S", "x_K", "v_1_gauge")
OPTIONAL_COLUMNS = ("t_meas", "segment")
# Accepted under another name when the canonical column is absent (rackfeederd's
# telemetry calls the bending signal v_1).
ALIASES = {"v_1_gauge": ("v_1",)}
DEFAULT_FREE = ("T_1y", "T_1x", "E", "k_d", "m_K")
LAG_PARAMS = {"T_1y": ("v_S", "y_S", "carriage"), "T_1x": ("v_K", "x_K", "cage")}
FIXED_PARAMS = ("l", "g")  # geometry and gravity are not identified

UNITS = {
    "m_S": "kg", "m_K": "kg", "theta_K": "kg m^2", "m_E": "kg", "rho": "kg/m^3",
    "A": "m^2", "E": "Pa", "I_zB": "m^4", "l": "m", "k_d": "s", "T_1y": "s",
    "T_1x": "s", "g": "m/s^2",
}  # fmt: skip


class IdentificationError(ValueError):
    """Identification failed (base class)."""


class LogError(IdentificationError):
    """The log is unusable: missing columns, non-finite values, too short."""


class NotIdentifiableError(IdentificationError):
    """The log does not excite the named free parameters enough."""

    def __init__(self, parameters: Sequence[str], reason: str) -> None:
        self.parameters = tuple(parameters)
        names = ", ".join(self.parameters)
        super().__init__(f"not identifiable from this log: {names}: {reason}")


# ---- the log ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Log:
    """An experiment log (columns documented in docs/identification.md).

    Row k: ``t`` [s] when the commands ``v_S``, ``v_K`` [m/s] of the row
    start to be held (one sample); ``y_S``, ``x_K``, ``v_1_gauge`` [m] the
    measurement available at t; optional ``t_meas`` [s] when that sample was
    taken (gives the measurement delay) and ``segment`` (experiment segment
    id, int). Indexable by column name like a dict."""

    t: FloatArray
    v_S: FloatArray
    v_K: FloatArray
    y_S: FloatArray
    x_K: FloatArray
    v_1_gauge: FloatArray
    t_meas: FloatArray | None = None
    segment: IntArray | None = None

    def __post_init__(self) -> None:
        n = None
        for name in REQUIRED_COLUMNS + OPTIONAL_COLUMNS:
            v = getattr(self, name)
            if v is None:
                continue
            arr = np.asarray(v, dtype=np.float64)
            if arr.ndim != 1:
                raise LogError(f"column {name} must be 1-D, got shape {arr.shape}")
            n = arr.size if n is None else n
            if arr.size != n:
                raise LogError(f"column {name} has {arr.size} rows, expected {n}")
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                raise LogError(
                    f"column {name} has {bad.size} non-finite value(s), first at row {bad[0]} "
                    f"(value {arr[bad[0]]})"
                )
            if name == "segment":
                if np.any(arr != np.round(arr)):
                    raise LogError("column segment must hold integers")
                arr = arr.astype(np.int64)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def from_mapping(cls, cols: Mapping[str, Any], source: str = "log") -> Log:
        """From a mapping of column name -> array; unknown keys are ignored."""
        cols = _resolve_aliases(cols)
        missing = [c for c in REQUIRED_COLUMNS if c not in cols]
        if missing:
            raise LogError(
                f"{source}: missing required column(s) {', '.join(missing)} "
                f"(have: {', '.join(map(str, cols)) or 'none'})"
            )
        kw = {c: cols[c] for c in REQUIRED_COLUMNS + OPTIONAL_COLUMNS if c in cols}
        return cls(**kw)

    def __len__(self) -> int:
        return int(self.t.size)

    def __getitem__(self, name: str) -> FloatArray | IntArray:
        if name not in self.columns:
            raise KeyError(name)
        return getattr(self, name)  # type: ignore[no-any-return]

    def __contains__(self, name: object) -> bool:
        return name in self.columns

    @property
    def columns(self) -> tuple[str, ...]:
        """The columns present, in file order."""
        return tuple(c for c in REQUIRED_COLUMNS + OPTIONAL_COLUMNS if getattr(self, c) is not None)

    @property
    def ts(self) -> float:
        """Sample time [s]: the median of the time steps."""
        if self.t.size < 2:
            raise LogError("log too short: fewer than 2 rows")
        return float(np.median(np.diff(self.t)))

    def to_dict(self) -> dict[str, FloatArray | IntArray]:
        return {c: self[c] for c in self.columns}

    def to_csv(self, path: str | os.PathLike[str]) -> None:
        """Write the CSV format of docs/identification.md."""
        cols = self.columns
        data = np.column_stack([self[c] for c in cols])
        fmt = ["%d" if c == "segment" else "%.17g" for c in cols]
        np.savetxt(path, data, fmt=fmt, delimiter=",", header=",".join(cols), comments="")


def read_log(path: str | os.PathLike[str]) -> Log:
    """Read a log CSV: a header line with column names, one row per sample.

    Lines starting with ``#`` are comments. The columns of
    :data:`REQUIRED_COLUMNS` must be present (a :class:`LogError` names the
    missing ones), ``t_meas`` and ``segment`` are used if present, any other
    column (e.g. more daemon telemetry) is ignored."""
    path = Path(path)
    header, rows = read_table(path, LogError)
    found = _resolve_aliases({h: i for i, h in enumerate(header)})
    missing = [c for c in REQUIRED_COLUMNS if c not in found]
    if missing:
        raise LogError(
            f"{path}: missing required column(s) {', '.join(missing)} (have: {', '.join(header)})"
        )
    wanted = {c: found[c] for c in REQUIRED_COLUMNS + OPTIONAL_COLUMNS if c in found}
    data: dict[str, list[float]] = {c: [] for c in wanted}
    for lineno, row in enumerate(rows, start=2):
        if len(row) < len(header):
            raise LogError(f"{path}: row {lineno} has {len(row)} fields, header {len(header)}")
        for c, i in wanted.items():
            cell = row[i].strip()
            try:
                data[c].append(float(cell) if cell else math.nan)
            except ValueError:
                raise LogError(
                    f"{path}: row {lineno}, column {c}: not a number: {cell!r}"
                ) from None
    try:
        return Log(**{c: np.asarray(v) for c, v in data.items()})
    except LogError as e:
        raise LogError(f"{path}: {e}") from None


def _resolve_aliases(cols: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(cols)
    for canon, alts in ALIASES.items():
        if canon not in out:
            for a in alts:
                if a in out:
                    out[canon] = out[a]
                    break
    return out


def as_log(log: Log | Mapping[str, Any] | str | os.PathLike[str]) -> Log:
    """A :class:`Log` from a Log, a mapping of columns or a CSV path."""
    if isinstance(log, Log):
        return log
    if isinstance(log, str | os.PathLike):
        return read_log(log)
    if isinstance(log, Mapping):
        return Log.from_mapping(log)
    raise TypeError(f"expected a Log, a mapping of columns or a path, got {type(log).__name__}")


# ---- small numerics --------------------------------------------------------------------


def _least_squares(
    fun: Callable[[FloatArray], FloatArray],
    x0: FloatArray,
    *,
    step: float = 1e-6,
    max_iter: int = 100,
    tol: float = 1e-12,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Levenberg-Marquardt on residuals ``fun(x)``, central-difference Jacobian
    with absolute step ``step`` (parametrise x to be O(1)). Returns (x, r, J)."""

    def jac(x: FloatArray) -> FloatArray:
        return _jacobian(fun, x, step)

    x = np.asarray(x0, dtype=np.float64).copy()
    r = fun(x)
    cost = float(r @ r)
    lam = 1e-3
    for _ in range(max_iter):
        J = jac(x)
        g = J.T @ r
        H = J.T @ J
        d = np.maximum(np.diag(H), 1e-12 * max(1.0, float(np.max(np.diag(H)))))
        improved = False
        while lam < 1e12:
            try:
                dx = np.linalg.solve(H + lam * np.diag(d), -g)
            except np.linalg.LinAlgError:
                lam *= 10
                continue
            r_new = fun(x + dx)
            c_new = float(r_new @ r_new)
            if math.isfinite(c_new) and c_new < cost:
                x, r, improved = x + dx, r_new, True
                rel = (cost - c_new) / max(cost, 1e-300)
                cost = c_new
                lam = max(lam / 5, 1e-12)
                break
            lam *= 5
        if not improved or rel < tol or float(np.max(np.abs(dx))) < 1e-12:
            break
    return x, r, jac(x)


def _golden(f: Callable[[float], float], a: float, b: float, tol: float = 1e-7) -> float:
    g = (math.sqrt(5) - 1) / 2
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    while b - a > tol:
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
    return (a + b) / 2


def _lstsq(X: FloatArray, y: FloatArray) -> FloatArray:
    """Least squares by the normal equations without BLAS (few columns)."""
    G = np.einsum("ij,ik->jk", X, X)
    return np.asarray(np.linalg.solve(G, np.einsum("ij,i->j", X, y)), dtype=np.float64)


def _covariance(J: FloatArray, ssr: float, scale: bool = True) -> FloatArray:
    """(J^T J)^-1, times the residual variance ssr / (n - p) if ``scale``."""
    n, k = J.shape
    cov = np.asarray(np.linalg.pinv(J.T @ J), dtype=np.float64)
    if scale:
        cov *= ssr / max(n - k, 1)
    return cov


def _runs(log: Log, ts: float) -> list[tuple[int, int]]:
    """Contiguous runs [i0, i1): split where the time step is not ts (1 %)."""
    dt = np.diff(log.t)
    cuts = np.flatnonzero(np.abs(dt - ts) > 0.01 * ts) + 1
    edges = [0, *cuts.tolist(), len(log)]
    return [(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]


# ---- 1. drive lags ---------------------------------------------------------------------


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
            c = _lstsq(X, ym) if lin is None else lin[j]
            sol.append(c)
            res.append(ym - X @ c)
        return np.concatenate(res), sol

    def ssr(self, T: float) -> float:
        r, _ = self.model(T)
        return float(np.einsum("i,i->", r, r))


def fit_lag(
    log: Log,
    name: str,
    *,
    delay: int | None = None,
    max_delay: int = 5,
    max_rel_stderr: float = 0.25,
) -> LagFit:
    """Fit T_1y (``name="T_1y"``) or T_1x to the log, see the module doc."""
    cmd, pos, what = LAG_PARAMS[name]
    u = np.asarray(log[cmd], dtype=np.float64)
    y = np.asarray(log[pos], dtype=np.float64)
    ts = log.ts
    runs = _runs(log, ts)
    if np.ptp(u) == 0.0:
        raise NotIdentifiableError([name], f"the {what} velocity command {cmd} is constant")
    delay, source = _delay(log, ts, delay)
    lo, hi = math.log(ts / 20), math.log(10.0)
    candidates = [delay] if delay is not None else list(range(max_delay + 1))
    best: tuple[float, int, float] | None = None
    ssr_by_delay = {}
    for d in candidates:
        prob = _LagProblem(u, y, runs, d, ts)
        if prob.n < 20:
            raise LogError(f"log too short for {name}: {prob.n} usable rows")
        grid = np.linspace(lo, hi, 41)
        vals = [prob.ssr(math.exp(g)) for g in grid]
        i = int(np.argmin(vals))
        a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
        lt = _golden(_in_log(prob.ssr), float(a), float(b), tol=1e-6)
        s = prob.ssr(math.exp(lt))
        ssr_by_delay[d] = s
        if best is None or s < best[0]:
            best = (s, d, lt)
    assert best is not None
    ssr, d, lt = best
    if source == "none":
        source = "estimated"
    T = math.exp(lt)
    prob = _LagProblem(u, y, runs, d, ts)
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
    se = float(math.sqrt(_covariance(J, ssr)[0, 0]))
    if lt <= lo + 0.05 or lt >= hi - 0.05 or not se < max_rel_stderr * T:
        raise NotIdentifiableError(
            [name],
            f"the {what} lag fit is ill-determined (T = {T:.4g} s +- {se:.2g} s); "
            f"excite {cmd} with steps or a chirp",
        )
    return LagFit(name, T, se, d, source, float(math.sqrt(ssr / prob.n)), prob.n, r, ssr_by_delay)


def _in_log(f: Callable[[float], float]) -> Callable[[float], float]:
    return lambda g: f(math.exp(g))


def _delay(log: Log, ts: float, delay: int | None) -> tuple[int | None, str]:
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


# ---- 2. modal estimates from free decays -----------------------------------------------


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
        return g - X @ _lstsq(X, g)

    z, r, _ = _least_squares(vp, np.zeros(2), step=1e-7)
    sig, w = s0 * math.exp(z[0]), w0 * (1 + 0.1 * z[1])
    X = basis(sig, w)
    c0, A, B = _lstsq(X, g)
    e = np.exp(-sig * tt)
    osc = e * (A * np.cos(w * tt) + B * np.sin(w * tt))
    J = np.column_stack(
        [X, -tt * osc, tt * e * (-A * np.sin(w * tt) + B * np.cos(w * tt))]
    )  # d model / d (c, A, B, sigma, w)
    ssr = float(r @ r)
    cov = _covariance(J, ssr)[3:, 3:]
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
    for a, b in _runs(log, ts):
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


# ---- 3. structural parameters ----------------------------------------------------------


def modal_model(p: Params, kappa: float, modes: int = 3) -> tuple[float, float]:
    """First bending mode (f_1 [Hz], zeta) of the truth plant's clamped-carriage
    model with ``modes`` Ritz functions at frozen kappa: the eigenvalue lambda
    with the smallest |lambda| of [[0, I], [-M^-1 K, -M^-1 D]] built from
    :meth:`rackfeeder.Plant.matrices`; f_1 = |lambda| / (2 pi), zeta =
    -Re(lambda) / |lambda|. (The design model's :func:`rackfeeder.model.first_mode`
    uses the printed eq. (5) instead, which differs for 0 < kappa < 1.)"""
    m = Plant(p, modes=modes, sensors=SensorConfig(noise=False), x_K=0.0).matrices(kappa)
    M, D, K = m["M_qq"], m["D"], m["K"]
    n = M.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -np.linalg.solve(M, D)]])
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 0]
    if lam.size == 0:
        raise IdentificationError("no oscillating mode in the model")
    l1 = lam[np.argmin(np.abs(lam))]
    return float(abs(l1) / (2 * math.pi)), float(-l1.real / abs(l1))


@dataclass(frozen=True)
class StructuralFit:
    names: tuple[str, ...]
    values: dict[str, float]
    stderr: dict[str, float]
    covariance: FloatArray  # of the relative changes ln(theta / theta_nominal)
    chi2: float
    dof: int
    residual_f: FloatArray  # model - measured [Hz]
    residual_zeta: FloatArray  # model - measured


def fit_structural(
    nominal: Params,
    names: Sequence[str],
    est: Sequence[ModalEstimate],
    *,
    modes: int = 3,
    max_rel_stderr: float = 0.25,
    f_floor: float = 1e-4,
    zeta_floor: float = 1e-2,
) -> StructuralFit:
    """Weighted least squares of (f_1, zeta)(kappa) over ``names``.

    Weights 1 / max(stderr, floor x value) (the floors, relative, cover the
    residual model error); parameters as ln(theta / theta_nominal), so they
    stay positive; covariance scaled by max(1, chi^2 / dof)."""
    names = tuple(names)
    kap = np.array([e.kappa for e in est])
    fm = np.array([e.f for e in est])
    zm = np.array([e.zeta for e in est])
    wf = np.maximum([e.f_stderr for e in est], f_floor * fm)
    wz = np.maximum([e.zeta_stderr for e in est], zeta_floor * zm)
    if 2 * len(est) < len(names):
        raise NotIdentifiableError(
            names,
            f"{len(est)} free-decay estimate(s) give {2 * len(est)} equations for "
            f"{len(names)} parameters; record free decays at more cage heights",
        )
    nom = np.array([getattr(nominal, k) for k in names])
    big = np.full(2 * len(est), 1e6)

    def params(z: FloatArray) -> Params:
        return nominal.replace(**{k: float(v) for k, v in zip(names, nom * np.exp(z), strict=True)})

    def res(z: FloatArray) -> FloatArray:
        try:
            p = params(z)
            mm = np.array([modal_model(p, k, modes) for k in kap])
        except (ParameterError, IdentificationError, np.linalg.LinAlgError):
            return big
        return np.concatenate([(mm[:, 0] - fm) / wf, (mm[:, 1] - zm) / wz])

    def check(J: FloatArray, cov: FloatArray, z: FloatArray, when: str) -> None:
        colnorm = np.linalg.norm(J, axis=0)
        dead = [k for k, c in zip(names, colnorm, strict=True) if not c > 1e-9 * colnorm.max()]
        if dead or not colnorm.max() > 0:
            raise NotIdentifiableError(
                dead or names,
                f"the first mode at the measured heights kappa = {np.round(kap, 3).tolist()} "
                "does not depend on it",
            )
        rel = np.sqrt(np.maximum(np.diag(cov), 0.0))
        weak = [k for k, s in zip(names, rel, strict=True) if not s < max_rel_stderr]
        if weak:
            detail = ", ".join(f"{k} +-{100 * s:.3g} %" for k, s in zip(names, rel, strict=True))
            corr = cov / np.outer(rel, rel)
            pairs = [
                f"{names[i]}/{names[j]}"
                for i in range(len(names))
                for j in range(i + 1, len(names))
                if abs(corr[i, j]) > 0.99 and (names[i] in weak or names[j] in weak)
            ]
            both = f"; only a combination of {', '.join(pairs)} is determined" if pairs else ""
            raise NotIdentifiableError(
                weak,
                f"{when}: relative standard errors {detail} from free decays at kappa = "
                f"{np.round(kap, 3).tolist()}{both} (E and m_K need kappa near 0 and near 1, "
                "k_d the damping)",
            )

    # Before the fit: is each parameter determined at all at the nominal point?
    z0 = np.zeros(len(names))
    r0 = res(z0)
    if r0 is big:
        raise IdentificationError("the nominal parameters do not give a valid model")
    J0 = _jacobian(res, z0)
    check(J0, _covariance(J0, 0.0, scale=False), z0, "at the nominal parameters")
    z, r, J = _least_squares(res, z0, step=1e-6)
    chi2 = float(r @ r)
    dof = r.size - len(names)
    cov = _covariance(J, 0.0, scale=False) * max(1.0, chi2 / dof if dof > 0 else 1.0)
    check(J, cov, z, "after the fit")
    vals = nom * np.exp(z)
    se = vals * np.sqrt(np.diag(cov))
    return StructuralFit(
        names,
        dict(zip(names, vals.tolist(), strict=True)),
        dict(zip(names, se.tolist(), strict=True)),
        cov,
        chi2,
        dof,
        r[: len(est)] * wf,
        r[len(est) :] * wz,
    )


def _jacobian(
    fun: Callable[[FloatArray], FloatArray], x: FloatArray, h: float = 1e-6
) -> FloatArray:
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        cols.append((fun(x + e) - fun(x - e)) / (2 * h))
    return np.column_stack(cols)


# ---- the result and the entry point ----------------------------------------------------


@dataclass(frozen=True)
class Fit:
    """The result of :func:`fit`."""

    params: Params  # the identified parameters (nominal for the fixed ones), validated
    nominal: Params
    free: tuple[str, ...]
    stderr: dict[str, float]  # per free parameter, same unit as the parameter
    lags: dict[str, LagFit]
    modal: list[ModalEstimate]
    structural: StructuralFit | None
    notes: list[str]
    modes: int

    @property
    def residuals(self) -> dict[str, FloatArray]:
        """Measured - model positions of the lag fits (``"y_S"``, ``"x_K"``),
        model - measured first-mode ``"f_1"`` [Hz] and ``"zeta"`` per height."""
        out: dict[str, FloatArray] = {}
        for name, lf in self.lags.items():
            out[LAG_PARAMS[name][1]] = lf.residual
        if self.structural is not None:
            out["f_1"] = self.structural.residual_f
            out["zeta"] = self.structural.residual_zeta
        return out

    def model_modes(self, params: Params | None = None) -> FloatArray:
        """(kappa, f_1, zeta) of ``params`` (default the identified ones) at the
        measured cage heights, shape (heights, 3)."""
        p = self.params if params is None else params
        return np.array([(e.kappa, *modal_model(p, e.kappa, self.modes)) for e in self.modal])

    def report(self, plots: str | os.PathLike[str] | None = None) -> str:
        """Text tables: nominal vs identified +- standard error, the lag fits
        and the per-height modal estimates. With ``plots`` a folder, also writes
        ``identify_modes.png`` (and ``identify_lags.png``) there."""
        lines = ["Identified parameters (+- one standard error)", ""]
        head = (
            f"{'parameter':<10} {'unit':<7} {'nominal':>13} {'identified':>13} "
            f"{'+- stderr':>11} {'change':>9}"
        )
        lines += [head, "-" * len(head)]
        for k in self.free:
            nom, val, se = getattr(self.nominal, k), getattr(self.params, k), self.stderr[k]
            lines.append(
                f"{k:<10} {UNITS.get(k, ''):<7} {nom:13.6g} {val:13.6g} {se:11.3g} "
                f"{100 * (val / nom - 1):+8.2f}%"
            )
        if self.lags:
            lines += ["", "Drive lags (eq. 9, 14)"]
            for lf in self.lags.values():
                lines.append(
                    f"  {lf.name}: {lf.n} samples, measurement delay {lf.delay} samples "
                    f"({lf.delay_source}), rms residual {1e6 * lf.rms:.2f} um"
                )
        if self.modal:
            lines += [
                "",
                f"First bending mode per cage height (model: truth-plant pencil, N = {self.modes})",
            ]
            h2 = (
                f"{'kappa':>6} {'f_1 meas [Hz]':>18} {'f_1 model':>10} {'zeta meas [%]':>18} "
                f"{'zeta model':>10} {'window [s]':>14}"
            )
            lines += [h2, "-" * len(h2)]
            mm = self.model_modes()
            for e, (_, f, z) in zip(self.modal, mm, strict=True):
                lines.append(
                    f"{e.kappa:6.3f} {e.f:9.4f} +-{e.f_stderr:7.1e} {f:10.4f} "
                    f"{100 * e.zeta:8.4f} +-{100 * e.zeta_stderr:7.1e} {100 * z:10.4f} "
                    f"{e.t_start:7.2f}-{e.t_end:<6.2f}"
                )
            if self.structural is not None:
                s = self.structural
                lines.append(f"  chi^2 = {s.chi2:.3g} for {s.dof} degrees of freedom")
        if self.notes:
            lines += ["", "Notes"] + [f"  {n}" for n in self.notes]
        if plots is not None:
            files = self._plots(Path(plots))
            lines += ["", "Plots: " + ", ".join(str(f) for f in files)]
        return "\n".join(lines)

    def _plots(self, folder: Path) -> list[Path]:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        folder.mkdir(parents=True, exist_ok=True)
        files = []
        if self.modal:
            kk = np.linspace(0.0, 1.0, 41)
            fig, ax = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
            for p, lab, sty in (
                (self.nominal, "nominal", "k--"),
                (self.params, "identified", "C0-"),
            ):
                mm = np.array([modal_model(p, k, self.modes) for k in kk])
                ax[0].plot(kk, mm[:, 0], sty, label=lab)
                ax[1].plot(kk, 100 * mm[:, 1], sty, label=lab)
            ka = [e.kappa for e in self.modal]
            ax[0].errorbar(
                ka,
                [e.f for e in self.modal],
                [e.f_stderr for e in self.modal],
                fmt="C3o",
                label="free decays",
            )
            ax[1].errorbar(
                ka,
                [100 * e.zeta for e in self.modal],
                [100 * e.zeta_stderr for e in self.modal],
                fmt="C3o",
            )
            ax[0].set_ylabel("$f_1$ [Hz]")
            ax[1].set_ylabel(r"$\zeta_1$ [%]")
            ax[1].set_xlabel(r"$\kappa$")
            ax[0].legend()
            for a in ax:
                a.grid(True, alpha=0.3)
            fig.tight_layout()
            files.append(folder / "identify_modes.png")
            fig.savefig(files[-1], dpi=110)
            plt.close(fig)
        if self.lags:
            fig, ax = plt.subplots(
                len(self.lags), 1, figsize=(7, 2.5 * len(self.lags)), squeeze=False
            )
            for a, lf in zip(ax[:, 0], self.lags.values(), strict=True):
                a.plot(1e6 * lf.residual, lw=0.5)
                a.set_ylabel(f"{LAG_PARAMS[lf.name][1]} residual [um]")
                a.set_title(f"{lf.name} = {lf.T:.5g} s +- {lf.stderr:.2g} s", fontsize=9)
                a.grid(True, alpha=0.3)
            ax[-1, 0].set_xlabel("sample")
            fig.tight_layout()
            files.append(folder / "identify_lags.png")
            fig.savefig(files[-1], dpi=110)
            plt.close(fig)
        return files


def fit(
    log: Log | Mapping[str, Any] | str | os.PathLike[str],
    nominal: Params | None = None,
    free: Sequence[str] = DEFAULT_FREE,
    *,
    delay: int | None = None,
    modes: int = 3,
    settle: float = 1.0,
    min_decay: float = 2.0,
    hold_tol: float = 1e-9,
    min_snr: float = 20.0,
    max_rel_stderr: float = 0.25,
    min_rows: int = 200,
) -> Fit:
    """Identify the ``free`` parameters from ``log`` (a :class:`Log`, a
    mapping of columns or a CSV path), starting from ``nominal`` (default
    ``Params.lab_rig()``), which also supplies every fixed parameter.

    ``delay``: the measurement delay in samples; None = from the ``t_meas``
    column if present, else estimated (0..5 samples, least residual of the lag
    fit). ``modes``: Ritz functions of the structural model. ``settle``,
    ``min_decay``, ``hold_tol``: free-decay window detection
    (:func:`decay_windows`); ``min_snr``: windows whose amplitude is below this
    multiple of the fit residual are not used; ``max_rel_stderr``: a free
    parameter with a larger relative standard error is reported as not
    identifiable."""
    log = as_log(log)
    p0 = Params.lab_rig() if nominal is None else nominal
    free = tuple(dict.fromkeys(free))
    known = Params.names()
    for k in free:
        if k not in known:
            raise ValueError(f"unknown parameter {k!r} in free (known: {', '.join(known)})")
        if k in FIXED_PARAMS:
            raise ValueError(f"{k} cannot be identified (geometry/gravity are fixed)")
    if len(log) < min_rows:
        raise LogError(f"log too short: {len(log)} rows, at least {min_rows} needed")
    ts = log.ts
    if not ts > 0:
        raise LogError("the time column t does not increase")
    notes: list[str] = []
    lags: dict[str, LagFit] = {}
    for k in free:
        if k in LAG_PARAMS:
            lags[k] = fit_lag(log, k, delay=delay, max_rel_stderr=max_rel_stderr)
    d_used, src = _delay(log, ts, delay)
    if d_used is None:
        d_used = next(iter(lags.values())).delay if lags else 1
        src = "estimated by the lag fit" if lags else "assumed (1 sample)"
    struct_names = [k for k in free if k not in LAG_PARAMS]
    est: list[ModalEstimate] = []
    est, skipped = modal_estimates(
        log, l=p0.l, delay=d_used, min_snr=min_snr, settle=settle, min_decay=min_decay,
        hold_tol=hold_tol,
    )  # fmt: skip
    notes += skipped
    notes.append(f"measurement delay {d_used} samples ({src})")
    notes += _lag_adequacy(log, lags, decay_windows(
        log, l=p0.l, delay=d_used, settle=settle, min_decay=min_decay, hold_tol=hold_tol
    ))  # fmt: skip
    structural = None
    if struct_names:
        if not est:
            raise NotIdentifiableError(
                struct_names,
                "no excited free-decay window (v_S = v_K = 0 held for "
                f"{settle + min_decay:g} s or more after exciting the beam)"
                + (f"; skipped: {'; '.join(skipped)}" if skipped else ""),
            )
        structural = fit_structural(
            p0, struct_names, est, modes=modes, max_rel_stderr=max_rel_stderr
        )
    values = {k: lf.T for k, lf in lags.items()}
    stderr = {k: lf.stderr for k, lf in lags.items()}
    if structural is not None:
        values.update(structural.values)
        stderr.update(structural.stderr)
    params = p0.replace(**values) if values else p0
    return Fit(params, p0, free, {k: stderr[k] for k in free}, lags, est, structural, notes, modes)


def _lag_adequacy(
    log: Log, lags: Mapping[str, LagFit], windows: Sequence[tuple[int, int, int]]
) -> list[str]:
    """Notes when a lag fit's residual is far above the position sensors'
    noise, estimated as the median std of the positions at rest (the
    free-decay windows)."""
    out = []
    for name, lf in lags.items():
        col = LAG_PARAMS[name][1]
        noise = [float(np.std(log[col][a:b])) for a, b, _ in windows]
        if not noise:
            continue
        floor = float(np.median(noise))
        if floor > 0 and lf.rms > 4 * floor:
            out.append(
                f"{name}: the lag fit's rms residual {1e6 * lf.rms:.1f} um is "
                f"{lf.rms / floor:.0f} x the {col} noise at rest ({1e6 * floor:.1f} um): the "
                "drive may not be a first-order lag (eq. 9/14); T is then an equivalent lag"
            )
    return out


# ---- command line ----------------------------------------------------------------------


def add_cli_parser(sub: Any) -> None:
    """Register ``rackfeeder identify`` on an argparse subparsers object."""
    s = sub.add_parser(
        "identify", help="identify parameters from an experiment log (docs/identification.md)"
    )
    s.add_argument(
        "log", help="log CSV (columns t, v_S, v_K, y_S, x_K, v_1_gauge[, t_meas, segment])"
    )
    s.add_argument("--out", required=True, help="write the identified parameters to this TOML")
    s.add_argument("--nominal", help="nominal parameter TOML (default: the embedded lab_rig)")
    s.add_argument("--free", default=",".join(DEFAULT_FREE), help="comma-separated free parameters")
    s.add_argument(
        "--delay", type=int, help="measurement delay [samples] (default: t_meas or estimated)"
    )
    s.add_argument("--modes", type=int, default=3, help="Ritz functions of the structural model")
    s.add_argument("--plots", help="folder for the identification plots")
    s.set_defaults(func=cmd_identify)


def cmd_identify(args: argparse.Namespace) -> int:
    """``rackfeeder identify LOG --out params.toml``: print the table, write the TOML."""
    nominal = Params.from_toml(args.nominal) if args.nominal else Params.lab_rig()
    free = [k.strip() for k in args.free.split(",") if k.strip()]
    result = fit(args.log, nominal=nominal, free=free, delay=args.delay, modes=args.modes)
    print(result.report(plots=args.plots))
    result.params.to_toml(args.out)
    print(f"\nwrote {args.out}")
    return 0
