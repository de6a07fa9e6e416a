"""Identification experiments: open-loop command sequences for the drive lags
and the beam, and :func:`run` to play them on :class:`rackfeeder.Plant`.

A :class:`Design` is a list of segments; :meth:`Design.compile` turns it into
sampled velocity commands (zero-order hold, one value per sample t_s) from a
starting cage height, so the same sequence can be replayed by the simulator
or by the daemon. Segment types:

- :class:`Steps` -- velocity steps 0, +a, 0, -a, 0, ... on one axis (eq. 9 or
  14), amplitude limited so that the drive's peak acceleration a / T_1 stays
  within the acceleration limit (with the nominal T_1).
- :class:`Chirp` -- a linear-frequency velocity sweep on one axis, amplitude
  limited by the velocity and acceleration limits at the top frequency.
- :class:`CageMove` -- the cage to a height kappa l (trapezoidal velocity
  command; a first-order lag preserves the integral of the command, so the
  cage ends at the target whatever T_1x is).
- :class:`FreeDecay` -- cage to kappa, a short carriage pulse (triangular
  velocity, acceleration +-accel, each half lasting half a nominal period of
  the first bending mode) or, in the simulator only, an initial tip deflection;
  then v_S = v_K = 0 held for ``hold`` seconds while the gauge is recorded.

The log format written by :func:`run` is documented in docs/identification.md
(:class:`rackfeeder.identify.Log`). :func:`write_commands` writes a design's
commands as the CSV the daemon plays open loop (``trajectory.source =
"commands"``, docs/daemon.md); its telemetry is a log for
:func:`rackfeeder.identify.fit` (``rf.read_log``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from rackfeeder._rackfeeder import TS_DEFAULT, Params, Plant
from rackfeeder.identify import Log, modal_model
from rackfeeder.sensors import SensorConfig
from rackfeeder.trajectory import Limits

FloatArray = npt.NDArray[np.float64]
Axis = Literal["y", "x"]

_MARGIN = 1e-3  # [m] the cage is kept this far from the beam's ends


@dataclass(frozen=True)
class Compiled:
    """One compiled segment: commands per sample and simulator-only events."""

    name: str
    v_S: FloatArray
    v_K: FloatArray
    deflect: dict[int, float] = field(default_factory=dict)  # sample index -> tip deflection


@dataclass(frozen=True)
class Steps:
    """Velocity steps 0, +a, 0, -a, ... (``cycles`` times), each held ``hold`` s.

    ``amplitude`` [m/s]; ``None`` = 0.9 min(v_max, a_max T_1,nominal)."""

    axis: Axis
    amplitude: float | None = None
    hold: float = 0.4
    cycles: int = 3


@dataclass(frozen=True)
class Chirp:
    """v = a sin(phi(t)), instantaneous frequency f0 -> f1 [Hz] linearly over
    ``duration`` s, a cosine taper of 10 % at both ends. ``f1 = None`` is three
    times the nominal corner frequency 1/(2 pi T_1); ``amplitude = None`` is
    0.8 min(v_max, a_max / (2 pi f1))."""

    axis: Axis
    amplitude: float | None = None
    f0: float = 0.5
    f1: float | None = None
    duration: float = 4.0


@dataclass(frozen=True)
class CageMove:
    """Cage to the height kappa l (clipped 1 mm inside the beam)."""

    kappa: float
    speed: float | None = None  # [m/s]; None = 0.5 v_x


@dataclass(frozen=True)
class FreeDecay:
    """Free decay of the beam at cage height kappa l.

    ``excite="pulse"``: after ``settle`` s at rest, a triangular carriage
    velocity pulse with acceleration +-``accel`` [m/s^2] (None = a_y / 4),
    each half lasting half a nominal first-mode period, in ``direction``
    (+1/-1). ``excite="deflect"`` (simulator only): the tip is deflected by
    ``deflection`` [m] at rest. Then ``hold`` s with v_S = v_K = 0."""

    kappa: float
    hold: float = 6.0
    excite: Literal["pulse", "deflect"] = "pulse"
    accel: float | None = None
    deflection: float = 0.01
    direction: int = 1
    settle: float = 0.3


Segment = Steps | Chirp | CageMove | FreeDecay


@dataclass(frozen=True)
class Design:
    """An experiment: ``segments`` played in order, sample time ``ts`` [s].

    ``nominal`` supplies l, T_1y, T_1x and the nominal first-mode frequency the
    segments are scaled with; ``limits`` the kinematic limits."""

    segments: tuple[Segment, ...]
    nominal: Params = field(default_factory=Params.lab_rig)
    limits: Limits = field(default_factory=Limits.paper)
    ts: float = TS_DEFAULT

    def compile(self, x_K0: float) -> list[Compiled]:
        """Sampled commands for a cage starting at height ``x_K0`` [m].

        Raises ValueError if a segment would take the cage off the beam."""
        if not (self.ts > 0 and math.isfinite(self.ts)):
            raise ValueError(f"ts must be positive and finite, got {self.ts}")
        p, lim, ts = self.nominal, self.limits, self.ts
        out: list[Compiled] = []
        x = float(x_K0)
        if not (math.isfinite(x) and 0.0 <= x <= p.l):
            raise ValueError(
                f"x_K0 = {x_K0} m: the starting cage height must lie on the beam [0, {p.l}]"
            )
        for i, seg in enumerate(self.segments):
            c = _compile(seg, p, lim, ts, x)
            x_path = x + ts * np.cumsum(c.v_K)
            if x_path.size and (x_path.min() < -1e-9 or x_path.max() > p.l + 1e-9):
                raise ValueError(
                    f"segment {i} ({c.name}) takes the cage to "
                    f"[{x_path.min():.4f}, {x_path.max():.4f}] m, off the beam [0, {p.l}]"
                )
            x = float(x_path[-1]) if x_path.size else x
            out.append(Compiled(f"{i}:{c.name}", c.v_S, c.v_K, c.deflect))
        return out

    def duration(self, x_K0: float | None = None) -> float:
        """Total duration [s] (from a cage at mid-height unless given)."""
        x0 = 0.5 * self.nominal.l if x_K0 is None else x_K0
        return self.ts * sum(c.v_S.size for c in self.compile(x0))


def standard_design(
    nominal: Params | None = None,
    *,
    limits: Limits | None = None,
    kappas: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0),
    hold: float = 6.0,
    excite: Literal["pulse", "deflect"] = "pulse",
    ts: float = TS_DEFAULT,
) -> Design:
    """The default experiment: cage to mid-height, steps and a chirp on both
    axes (drive lags), then a free decay at each cage height in ``kappas``
    (alternating pulse directions, so the carriage returns near its start)."""
    p = Params.lab_rig() if nominal is None else nominal
    segs: list[Segment] = [
        CageMove(0.5),
        Steps("y"),
        Steps("x"),
        Chirp("y"),
        Chirp("x"),
    ]
    segs += [
        FreeDecay(k, hold=hold, excite=excite, direction=1 if j % 2 == 0 else -1)
        for j, k in enumerate(kappas)
    ]
    return Design(
        tuple(segs), nominal=p, limits=Limits.paper() if limits is None else limits, ts=ts
    )


def write_commands(design: Design, path: str | os.PathLike[str], x_K0: float) -> int:
    """Write ``design``'s commands from a cage at ``x_K0`` [m] as CSV for
    rackfeederd (columns ``t, v_S, v_K, segment``; one row per sample t_s,
    t from 0). Returns the number of rows. A free decay excited by
    ``"deflect"`` exists only in the simulator and is rejected."""
    compiled = design.compile(x_K0)
    for c in compiled:
        if c.deflect:
            raise ValueError(
                f"segment {c.name} deflects the tip directly (excite='deflect'): only the "
                "simulator can do that; use excite='pulse' for the machine"
            )
    v_S = np.concatenate([c.v_S for c in compiled])
    v_K = np.concatenate([c.v_K for c in compiled])
    seg = np.concatenate([np.full(c.v_S.size, i, dtype=np.int64) for i, c in enumerate(compiled)])
    t = design.ts * np.arange(v_S.size)
    with open(path, "w", encoding="utf-8") as f:
        f.write(f"# rackfeeder experiment: {len(compiled)} segments, ts = {design.ts} s, ")
        f.write(f"cage from x_K = {x_K0} m\n")
        f.write("t,v_S,v_K,segment\n")
        for tk, s, k, g in zip(t.tolist(), v_S.tolist(), v_K.tolist(), seg.tolist(), strict=True):
            f.write(f"{tk!r},{s!r},{k!r},{g}\n")
    return int(v_S.size)


def run(plant: Plant, design: Design) -> Log:
    """Play ``design`` on ``plant`` (open loop) and record the log.

    Row k: ``t`` = time the commands of row k start to be held, ``v_S``,
    ``v_K`` = the commands, ``y_S``, ``x_K``, ``v_1_gauge`` = the measurement
    available at t (the one a controller would use for that command),
    ``t_meas`` = when that sample was taken, ``segment`` = the design's
    segment index. The plant is stepped in place."""
    if abs(plant.ts - design.ts) > 1e-12:
        raise ValueError(f"plant ts {plant.ts} differs from the design's ts {design.ts}")
    compiled = design.compile(plant.measurement.x_K)
    n = sum(c.v_S.size for c in compiled)
    cols = {k: np.empty(n) for k in ("t", "v_S", "v_K", "y_S", "x_K", "v_1_gauge", "t_meas")}
    seg = np.empty(n, dtype=np.int64)
    meas = plant.measurement
    row = 0
    for s, c in enumerate(compiled):
        for k in range(c.v_S.size):
            if k in c.deflect:
                plant.set_tip_deflection(c.deflect[k])
            u_y, u_x = float(c.v_S[k]), float(c.v_K[k])
            cols["t"][row] = plant.t
            cols["v_S"][row] = u_y
            cols["v_K"][row] = u_x
            cols["y_S"][row] = meas.y_S
            cols["x_K"][row] = meas.x_K
            cols["v_1_gauge"][row] = meas.v_1_gauge
            cols["t_meas"][row] = meas.t
            seg[row] = s
            meas = plant.step(u_y, u_x)
            row += 1
    return Log(**cols, segment=seg)


# ---- segment compilers -------------------------------------------------------------------


def _n(duration: float, ts: float) -> int:
    return max(1, int(round(duration / ts)))


def _axis_limits(axis: Axis, p: Params, lim: Limits) -> tuple[float, float, float]:
    if axis == "y":
        return lim.v_y, lim.a_y, p.T_1y
    if axis == "x":
        return lim.v_x, lim.a_x, p.T_1x
    raise ValueError(f"axis must be 'y' or 'x', got {axis!r}")


def _on_axis(axis: Axis, v: FloatArray) -> tuple[FloatArray, FloatArray]:
    z = np.zeros_like(v)
    return (v, z) if axis == "y" else (z, v)


def _trapezoid(dist: float, v_max: float, a_max: float, ts: float) -> FloatArray:
    """Velocity samples whose sum times ts is exactly ``dist``."""
    if dist == 0.0:
        return np.zeros(0)
    d = abs(dist)
    t_a = min(v_max / a_max, math.sqrt(d / a_max))
    v_pk = a_max * t_a
    t_c = max(0.0, d / v_pk - t_a)
    n_a, n_c = _n(t_a, ts), int(round(t_c / ts))
    ramp = np.arange(1, n_a + 1) / n_a
    shape = np.concatenate([ramp, np.ones(n_c), ramp[::-1][1:], [0.0]])
    return math.copysign(1.0, dist) * shape * d / (ts * shape.sum())


def _compile(seg: Segment, p: Params, lim: Limits, ts: float, x: float) -> Compiled:
    if isinstance(seg, Steps):
        v_max, a_max, T = _axis_limits(seg.axis, p, lim)
        a = 0.9 * min(v_max, a_max * T) if seg.amplitude is None else float(seg.amplitude)
        if not (0 < a <= v_max):
            raise ValueError(f"step amplitude {a} must be in (0, {v_max}] m/s")
        m = _n(seg.hold, ts)
        pattern = np.concatenate([np.zeros(m), np.full(m, a), np.zeros(m), np.full(m, -a)])
        v = np.concatenate([np.tile(pattern, seg.cycles), np.zeros(m)])
        vs, vk = _on_axis(seg.axis, v)
        return Compiled(f"steps_{seg.axis}", vs, vk)
    if isinstance(seg, Chirp):
        v_max, a_max, T = _axis_limits(seg.axis, p, lim)
        f1 = 3.0 / (2 * math.pi * T) if seg.f1 is None else float(seg.f1)
        f1 = min(f1, 0.4 / ts)
        amp = (
            0.8 * min(v_max, a_max / (2 * math.pi * f1))
            if seg.amplitude is None
            else float(seg.amplitude)
        )
        n = _n(seg.duration, ts)
        t = np.arange(n) * ts
        phase = 2 * math.pi * (seg.f0 * t + 0.5 * (f1 - seg.f0) / seg.duration * t**2)
        taper = np.ones(n)
        m = max(1, n // 10)
        w = 0.5 * (1 - np.cos(np.pi * np.arange(m) / m))
        taper[:m], taper[n - m :] = w, w[::-1]
        v = amp * taper * np.sin(phase)
        v = np.concatenate([v, np.zeros(_n(0.3, ts))])
        vs, vk = _on_axis(seg.axis, v)
        return Compiled(f"chirp_{seg.axis}", vs, vk)
    if isinstance(seg, CageMove):
        target = min(max(seg.kappa * p.l, _MARGIN), p.l - _MARGIN)
        speed = 0.5 * lim.v_x if seg.speed is None else seg.speed
        vk = np.concatenate([_trapezoid(target - x, speed, 0.5 * lim.a_x, ts), np.zeros(1)])
        return Compiled(f"cage_to_{seg.kappa:g}", np.zeros_like(vk), vk)
    if isinstance(seg, FreeDecay):
        mv = _compile(CageMove(seg.kappa), p, lim, ts, x)
        parts_s, parts_k = [mv.v_S], [mv.v_K]
        deflect: dict[int, float] = {}
        if seg.excite == "pulse":
            rest = _n(seg.settle, ts)
            f_nom = modal_model(p, min(max(seg.kappa, 0.0), 1.0))[0]
            half = _n(0.5 / f_nom, ts)
            accel = 0.25 * lim.a_y if seg.accel is None else float(seg.accel)
            if not (0 < accel <= lim.a_y):
                raise ValueError(f"pulse acceleration {accel} must be in (0, {lim.a_y}] m/s^2")
            up = accel * ts * np.arange(1, half + 1)
            pulse = np.sign(seg.direction or 1) * np.concatenate([up, up[::-1][1:], [0.0]])
            if np.abs(pulse).max() > lim.v_y:
                raise ValueError("the excitation pulse exceeds the carriage velocity limit")
            parts_s += [np.zeros(rest), pulse]
            parts_k += [np.zeros(rest), np.zeros(pulse.size)]
        elif seg.excite == "deflect":
            deflect[mv.v_S.size] = float(seg.deflection)
        else:
            raise ValueError(f"excite must be 'pulse' or 'deflect', got {seg.excite!r}")
        m = _n(seg.hold, ts)
        parts_s.append(np.zeros(m))
        parts_k.append(np.zeros(m))
        return Compiled(
            f"decay_{seg.kappa:g}", np.concatenate(parts_s), np.concatenate(parts_k), deflect
        )
    raise TypeError(f"unknown segment {seg!r}")


def validation_report(
    payloads: tuple[float, ...] = (6.0, 9.0, 12.0),
    *,
    nominal: Params | None = None,
    seed: int = 100,
    modes: int = 3,
) -> str:
    """Identify simulated machines and compare with the truth (Markdown).

    For each m_K in ``payloads``: a truth plant (``modes`` Ritz functions,
    default sensors: noise, quantisation, 1-sample delay, seed ``seed + m_K``)
    whose T_1y, T_1x, E, k_d are off the nominal by -10 %, +12 %, -5 %, +25 %,
    runs :func:`standard_design`; the log is fitted from ``nominal`` (default
    lab_rig) with free T_1y, T_1x, E, k_d, m_K. Reports true vs identified +-
    stderr, and the worst first-mode f_1 / zeta error of the identified
    model over kappa = 0, 0.1, ..., 1 against the truth plant."""
    from rackfeeder.identify import fit as identify_fit

    p0 = Params.lab_rig() if nominal is None else nominal
    rows = [
        "| m_K true [kg] | parameter | true | identified | +- stderr | error |",
        "|---|---|---|---|---|---|",
    ]
    for m_K in payloads:
        truth = p0.replace(
            m_K=m_K, T_1y=0.9 * p0.T_1y, T_1x=1.12 * p0.T_1x, E=0.95 * p0.E, k_d=1.25 * p0.k_d
        )
        plant = Plant(truth, sensors=SensorConfig(seed=seed + int(m_K)), modes=modes)
        log = run(plant, standard_design(p0))
        res = identify_fit(log, nominal=p0)
        for k in res.free:
            tv, iv = getattr(truth, k), getattr(res.params, k)
            rows.append(
                f"| {m_K:g} | {k} | {tv:.6g} | {iv:.6g} | {res.stderr[k]:.2g} | "
                f"{100 * (iv / tv - 1):+.3f} % |"
            )
        err_f, err_z = 0.0, 0.0
        for kappa in np.linspace(0.0, 1.0, 11):
            ft, zt = modal_model(truth, float(kappa), modes)
            fi, zi = modal_model(res.params, float(kappa))
            err_f, err_z = max(err_f, abs(fi / ft - 1)), max(err_z, abs(zi / zt - 1))
        est_f = max(abs(e.f / modal_model(truth, e.kappa, modes)[0] - 1) for e in res.modal)
        est_z = max(abs(e.zeta / modal_model(truth, e.kappa, modes)[1] - 1) for e in res.modal)
        rows.append(
            f"| {m_K:g} | f_1, zeta (model, max over kappa) | | | | "
            f"{100 * err_f:.3f} %, {100 * err_z:.2f} % |"
        )
        rows.append(
            f"| {m_K:g} | f_1, zeta (free decays, max over {len(res.modal)} heights) | | | | "
            f"{100 * est_f:.3f} %, {100 * est_z:.2f} % |"
        )
    return "\n".join(rows)
