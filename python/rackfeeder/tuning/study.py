"""The box study: one controller configuration over a box of plant parameters.

:func:`points` gives the box's corners, midpoints and random interior points
(and a training sample disjoint from them); :func:`evaluate` runs a
controller on points x scenarios x noise seeds with ``rf.sweep`` and returns
one :class:`~rackfeeder.tuning.criteria.Verdict` per run; :func:`summary` the
issue's table row.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import itertools
import math
import statistics
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from rackfeeder import scenarios, sweep
from rackfeeder._rackfeeder import Limits, Params, Trajectory, plan_moves
from rackfeeder.simulation import ControllerConfig, PlantConfig, simulate
from rackfeeder.sweep.cases import Case, CaseTemplate, scaled_params
from rackfeeder.tuning.criteria import Bounds, Verdict, verdict

__all__ = [
    "ISSUE_BOX",
    "RIG_PLANT",
    "DisturbanceRun",
    "Run",
    "disturbance_settling",
    "evaluate",
    "fig8",
    "held_out_points",
    "machine_controller",
    "machine_scenarios",
    "machine_trajectory",
    "payload_told",
    "points",
    "summary",
]

#: The uncertainty box of the acceptance criteria (factors of the nominal values).
ISSUE_BOX: dict[str, tuple[float, float]] = {
    "m_K": (0.75, 2.0),
    "E": (0.9, 1.1),
    "T_1y": (0.8, 1.2),
    "T_1x": (0.9, 1.1),
}

#: The plant of the study: truth plant N = 3, rig noise, one-sample measurement delay.
RIG_PLANT = PlantConfig(kind="truth", modes=3, noise=True, delay_steps=1)

Kind = Literal["corners", "midpoints", "random", "train"]


def points(
    box: Mapping[str, tuple[float, float]],
    kind: Kind,
    *,
    samples: int = 8,
    seed: int = 0,
    shrink: float = 0.8,
) -> list[dict[str, float]]:
    """Factor points of ``box``.

    ``"corners"``: the 2^d corners; ``"midpoints"``: the centre and the 2 d
    face centres; ``"random"``: ``samples`` uniform interior points from
    ``numpy.random.default_rng(seed)``; ``"train"``: the corners of the box
    shrunk by ``shrink`` towards its centre plus ``samples`` random points (a
    training sample that reaches near the corners without containing them).
    """
    names = list(box)
    lo = np.array([box[n][0] for n in names])
    hi = np.array([box[n][1] for n in names])
    centre = 0.5 * (lo + hi)
    rows: list[np.ndarray] = []
    if kind == "corners":
        rows = [np.array(c) for c in itertools.product(*zip(lo, hi, strict=True))]
    elif kind == "midpoints":
        rows = [centre]
        for i in range(len(names)):
            for end in (lo, hi):
                r = centre.copy()
                r[i] = end[i]
                rows.append(r)
    elif kind in ("random", "train"):
        if kind == "train":
            half = 0.5 * shrink * (hi - lo)
            rows = [
                centre + np.array(s) * half
                for s in itertools.product(*([(-1.0, 1.0)] * len(names)))
            ]
        rng = np.random.default_rng(seed)
        rows += list(rng.uniform(lo, hi, size=(samples, len(names))))
    else:
        raise ValueError(f"points: unknown kind {kind!r}")
    return [{n: float(v) for n, v in zip(names, r, strict=True)} for r in rows]


def held_out_points(
    box: Mapping[str, tuple[float, float]], samples: int = 8, seed: int = 1
) -> list[dict[str, float]]:
    """The held-out points of ``box``: its corners, its centre and face centres,
    and ``samples`` random interior points of ``seed``."""
    return (
        points(box, "corners")
        + points(box, "midpoints")
        + points(box, "random", samples=samples, seed=seed)
    )


def machine_controller(p: Params, limits: Limits, ts: float = 0.003) -> ControllerConfig:
    """The ``robust`` preset (row 3d) scaled to machine ``p``.

    The horizon covers the same fraction of the first-mode period (at kappa =
    0.5) as the preset's M does on the lab rig; the command limits are the
    same multiples of the kinematic limits as on the lab rig (1.5 v_y, 5/3 v_x).
    """
    from rackfeeder import model

    base = ControllerConfig.robust()
    f_lab = model.first_mode(Params.lab_rig(), 0.5)[0]
    f = model.first_mode(p, 0.5)[0]
    horizon = max(2, round(base.horizon * f_lab / f * base.ts / ts))
    return dataclasses.replace(
        base,
        horizon=horizon,
        ts=ts,
        v_S_max=1.5 * limits.v_y,
        v_K_max=5.0 / 3.0 * limits.v_x,
    )


def machine_trajectory(limits: Limits) -> str:
    """The run file's ``[trajectory] source`` for a machine with ``limits``: the
    first of :func:`machine_scenarios` (``"paper"`` for ``Limits.paper()``, else
    ``"industrial"``)."""
    return "paper" if limits == Limits.paper() else "industrial"


def machine_scenarios(p: Params, limits: Limits) -> dict[str, Trajectory]:
    """The two scenarios of the study for machine ``p``.

    The lab rig (``limits == Limits.paper()``): the paper scenario and
    ``scenarios.mixed`` with a 3 m y move; another machine: the industrial
    scenario and ``mixed`` with a 30 m y move under ``limits``.
    """
    if machine_trajectory(limits) == "paper":
        return {"paper": scenarios.paper(p), "mixed": scenarios.mixed(p, y_long=3.0)}
    return {
        "industrial": scenarios.industrial(p),
        "mixed": scenarios.mixed(p, limits=limits, y_long=30.0),
    }


@dataclass(frozen=True)
class Run:
    """One run of a study: where, which scenario and seed, its verdict, and the
    plant settings it ran on."""

    factors: dict[str, float]
    scenario: str
    seed: int
    verdict: Verdict
    plant: PlantConfig = RIG_PLANT

    def where(self) -> str:
        """The box point, scenario and seed as the docs' tables print them:
        ``m_K x 2, E x 0.9, ... (paper, seed 1)``."""
        f = ", ".join(f"{k} x {v:.3g}" for k, v in self.factors.items())
        return f"{f} ({self.scenario}, seed {self.seed})"


def evaluate(
    nominal: Params,
    controller: ControllerConfig,
    pts: Sequence[Mapping[str, float]],
    trajectories: Mapping[str, Trajectory],
    seeds: Sequence[int],
    bounds: Bounds,
    *,
    plant: PlantConfig = RIG_PLANT,
    backend: sweep.runner.Backend = "processes",
    workers: int | None = None,
    design: Callable[[Params], Params] | None = None,
) -> list[Run]:
    """Runs ``controller`` (designed on ``nominal``) on every point x scenario x seed.

    ``design`` maps the plant's parameters at a point to the controller's
    design parameters there (default: always ``nominal``; e.g. the payload told
    to the controller: ``lambda pp: nominal.replace(m_K=pp.m_K)``).
    """
    cases: list[Case] = []
    meta: list[tuple[dict[str, float], str, int]] = []
    for pt in pts:
        for name, traj in trajectories.items():
            at = CaseTemplate(nominal, None, controller, plant, traj, list(seeds), design)
            cases += at.cases([(pt, {})], start=len(cases))
            meta += [(dict(pt), name, s) for s in seeds]
    table = sweep.run(cases, backend=backend, workers=workers, progress=False)
    rows = table.to_pylist()
    return [
        Run(f, name, s, verdict(row, bounds), plant)
        for (f, name, s), row in zip(meta, rows, strict=True)
    ]


def payload_told(
    nominal: Params, controller: ControllerConfig, bounds: Bounds
) -> tuple[ControllerConfig, Callable[[Params], Params], Bounds]:
    """The case 'payload announced per move': the controller told the plant's
    m_K from the start. Returns the configuration (``adaptation.payload_known``:
    the design m_K is a told payload, as an announced one is in the loop: no
    ``prior_factor`` shift, its prior weighted ``announced_weight_factor``
    times more), the ``design`` map for :func:`evaluate`, and the bounds: 3/4
    of the later-move bound in every move (1.5 mm on the lab rig)."""
    ad = dataclasses.replace(controller.adaptation, payload_known=True)
    told = dataclasses.replace(
        bounds, first_move=0.75 * bounds.later_moves, later_moves=0.75 * bounds.later_moves
    )
    return (
        dataclasses.replace(controller, adaptation=ad),
        lambda pp: nominal.replace(m_K=pp.m_K),
        told,
    )


def summary(runs: Sequence[Run]) -> dict[str, object]:
    """Passing / bounded counts, median max |e_y| in motion, the runs with the
    largest max |e_y| in motion and with the largest score."""
    passing = sum(r.verdict.passes for r in runs)
    bounded = sum(r.verdict.bounded for r in runs)
    motion = [r.verdict.motion for r in runs]
    return {
        "n": len(runs),
        "passes": passing,
        "bounded": bounded,
        "median_motion": statistics.median(motion),
        "worst_motion": max(runs, key=lambda r: r.verdict.motion),
        "worst_score": max(runs, key=lambda r: r.verdict.score),
    }


def with_factor(run_pts: Sequence[Mapping[str, float]], **fixed: float) -> list[dict[str, float]]:
    """The points with some factors fixed (e.g. ``T_1x=1.1``)."""
    return [{**p, **fixed} for p in run_pts]


@dataclass(frozen=True)
class DisturbanceRun:
    """One Fig. 8 run: where, the seed, and the time after switch-on from which
    |v_1| stays below the level [s] (``inf``: not within the run); ``score`` is
    the settling time over its bound (<= 1 passes; ``nan`` without a bound)."""

    factors: dict[str, float]
    seed: int
    settling_time: float
    score: float = math.nan
    plant: PlantConfig = RIG_PLANT


def _settled_after(t: np.ndarray, v_1: np.ndarray, t_from: float, level: float) -> float:
    """The time after ``t_from`` from which |v_1| stays below ``level`` (inf if never)."""
    late = np.nonzero((t >= t_from) & ~(np.abs(v_1) < level))[0]
    if late.size == 0:
        return 0.0
    if late[-1] + 1 >= t.size:
        return math.inf
    return float(t[late[-1] + 1] - t_from)


def _disturbance_run(
    args: tuple[Params, Params, ControllerConfig, PlantConfig, float, float, float, int],
) -> float:
    design, pp, controller, plant, v0, t_on, duration, seed = args
    rest = plan_moves([(0.5, 0.5 * design.l)], dwell=t_on + duration)
    dist = dataclasses.replace(plant, disturbance_v_1=v0, disturbance_t_on=t_on)
    r = simulate(rest, params=design, plant_params=pp, controller=controller, plant=dist, seed=seed)
    return _settled_after(np.asarray(r.t), np.asarray(r.v_1), t_on, 0.05 * v0)


def disturbance_settling(
    nominal: Params,
    controller: ControllerConfig,
    pts: Sequence[Mapping[str, float]],
    seeds: Sequence[int],
    *,
    v0: float = 0.010,
    t_on: float = 1.0,
    duration: float = 3.0,
    plant: PlantConfig = RIG_PLANT,
    backend: sweep.runner.Backend = "processes",
    workers: int | None = None,
) -> list[DisturbanceRun]:
    """Fig. 8 over a box: the beam deflected by ``v0`` [m] at rest at kappa = 0.5,
    the controller (designed on ``nominal``) switched on at ``t_on`` [s], run for
    ``duration`` s more on the plant of each point; the time until the first Ritz
    coordinate stays within 5 % of ``v0``. Local processes (``workers``), or in
    this process with ``backend="serial"``."""
    jobs = [
        (nominal, scaled_params(nominal, "point", pt), controller, plant, v0, t_on, duration, s)
        for pt in pts
        for s in seeds
    ]
    if backend == "serial":
        settle = [_disturbance_run(j) for j in jobs]
    else:
        with cf.ProcessPoolExecutor(max_workers=workers) as ex:
            settle = list(ex.map(_disturbance_run, jobs, chunksize=4))
    meta = [(dict(pt), s) for pt in pts for s in seeds]
    return [DisturbanceRun(f, s, t, plant=plant) for (f, s), t in zip(meta, settle, strict=True)]


def fig8(
    nominal: Params,
    controller: ControllerConfig,
    pts: Sequence[Mapping[str, float]],
    seeds: Sequence[int],
    bounds: Bounds,
    *,
    plant: PlantConfig = RIG_PLANT,
    backend: sweep.runner.Backend = "processes",
    workers: int | None = None,
) -> list[DisturbanceRun]:
    """:func:`disturbance_settling` with the deflection and the time bound of
    ``bounds`` (``fig8_v_1``, ``fig8_settle``), each run scored against it."""
    runs = disturbance_settling(
        nominal,
        controller,
        pts,
        seeds,
        v0=bounds.fig8_v_1,
        duration=max(3.0, 6.0 * bounds.fig8_settle),
        plant=plant,
        backend=backend,
        workers=workers,
    )
    return [dataclasses.replace(r, score=r.settling_time / bounds.fig8_settle) for r in runs]
