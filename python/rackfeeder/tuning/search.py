"""``rf.tune``: one controller configuration for a machine and an uncertainty box.

A budgeted quasi-random search (``scipy.stats.qmc.Sobol``, seeded) over the
MPC horizon M, the step width eta and the regularisation mu (and, with
``observer_noise``, the Kalman observers' process noise levels
:data:`OBSERVER_NOISE`, as factors of the base's); every candidate runs on
one or more truth plants (``plants``) and a *training* sample of the box,
with ``disturbance`` the Fig. 8 case too
(:func:`rackfeeder.tuning.study.points` ``"train"``: the box's corners
shrunk towards the centre and random interior points, training noise
seeds); the candidate with the smallest worst-case score
(:func:`rackfeeder.tuning.criteria.verdict`; ties: the smaller median) wins
and is then evaluated on *held-out* points (the box's own corners, its
midpoints, random interior points of another seed) with other noise seeds.
Only the held-out figures are reported as the result. The budget is
``budget`` candidates x plants x training points x scenarios x training
seeds runs.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rackfeeder._rackfeeder import Limits, Params, Trajectory
from rackfeeder.simulation import AdaptationSettings, ControllerConfig, PlantConfig
from rackfeeder.sweep.runner import Backend
from rackfeeder.tuning import study
from rackfeeder.tuning.criteria import Bounds
from rackfeeder.tuning.study import (
    RIG_PLANT,
    DisturbanceRun,
    Run,
    evaluate,
    fig8,
    held_out_points,
    points,
)

__all__ = ["OBSERVER_NOISE", "Candidate", "TuneResult", "run_toml", "tune"]

#: The Kalman noise levels ``tune(observer_noise=True)`` searches (the
#: measurement noise levels are the sensors' and stay).
OBSERVER_NOISE = ("q_y_S_ddot", "q_v_1_ddot", "q_d", "q_higher_modes")


@dataclass(frozen=True)
class Candidate:
    """One candidate of the search and its training figures."""

    controller: ControllerConfig
    worst_score: float
    median_score: float


@dataclass(frozen=True)
class TuneResult:
    """The chosen configuration, the search and the held-out evaluation."""

    nominal: Params
    controller: ControllerConfig
    candidates: list[Candidate]
    train_runs: int
    held_out: list[study.Run]
    bounds: Bounds
    #: The Fig. 8 runs on the held-out points and seeds (``disturbance`` only).
    held_out_fig8: list[DisturbanceRun] = field(default_factory=list)
    #: The run file's ``[trajectory] source``: the machine's first study scenario.
    trajectory: str = "paper"

    def held_out_summary(self) -> dict[str, object]:
        """:func:`rackfeeder.tuning.study.summary` of the held-out runs."""
        return study.summary(self.held_out)

    def to_toml(self) -> str:
        """:func:`run_toml` of the nominal parameters, the chosen controller and
        the machine's scenario."""
        return run_toml(self.nominal, self.controller, self.trajectory)

    def write_toml(self, path: str | Path) -> None:
        """Writes :meth:`to_toml` to ``path``."""
        Path(path).write_text(self.to_toml())


def run_toml(nominal: Params, controller: ControllerConfig, trajectory: str = "paper") -> str:
    """A run file in the daemon's config schema (``rackfeeder simulate --config``
    and ``rackfeederd --config`` read it): ``nominal`` as ``[params]``,
    ``controller`` as ``preset = "robust"`` plus the keys that differ from that
    preset, and ``trajectory`` (``"paper"``, the schema's default, or
    ``"industrial"``: that scenario with its own limits) as ``[trajectory]
    source``."""
    if trajectory not in ("paper", "industrial"):
        raise ValueError(
            f"run_toml: trajectory = {trajectory!r}: expected 'paper' or 'industrial' "
            "(write another [trajectory] by hand)"
        )
    lines = ["# rackfeeder tune: the controller for the nominal parameters below", ""]
    lines.append("[params]")
    lines += [f"{k} = {v!r}" for k, v in nominal.to_dict().items()]
    preset = dataclasses.asdict(ControllerConfig.robust())
    chosen = dataclasses.asdict(controller)
    if chosen["ts"] != preset["ts"]:
        raise ValueError(
            f"to_toml: ts = {chosen['ts']} s differs from the daemon's period; "
            "write [rt] period_us by hand"
        )
    lines += ["", "[controller]", 'preset = "robust"']
    tables: list[str] = []
    for k, v in chosen.items():
        if v == preset[k]:
            continue
        if isinstance(v, dict):
            tables += ["", f"[controller.{k}]"]
            tables += [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items() if vv != preset[k][kk]]
        elif v is None:
            raise ValueError(f"to_toml: controller.{k} = None differs from the preset")
        else:
            lines.append(f"{k} = {_toml_value(v)}")
    if trajectory != "paper":
        tables += ["", "[trajectory]", f'source = "{trajectory}"']
    return "\n".join(lines + tables) + "\n"


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


def _candidates(
    base: ControllerConfig,
    horizon: tuple[int, int],
    eta: tuple[float, float],
    log10_mu: tuple[float, float],
    budget: int,
    seed: int,
    log10_q: float | None = None,
) -> list[ControllerConfig]:
    """``base`` and ``budget - 1`` Sobol points; with ``log10_q`` each noise level
    of :data:`OBSERVER_NOISE` also varies by a factor 10^[-log10_q, log10_q]."""
    from scipy.stats import qmc  # type: ignore[import-untyped]

    out = [base]
    n = budget - 1
    if n <= 0:
        return out
    q = OBSERVER_NOISE if log10_q is not None else ()
    sobol = qmc.Sobol(d=3 + len(q), scramble=True, seed=seed)
    u = sobol.random(1 << max(0, math.ceil(math.log2(n))))[:n]
    span = log10_q or 0.0
    lo = np.array([horizon[0], eta[0], log10_mu[0]] + [-span] * len(q), dtype=float)
    hi = np.array([horizon[1], eta[1], log10_mu[1]] + [span] * len(q), dtype=float)
    for row in qmc.scale(u, lo, hi):
        noise = {
            k: getattr(base.kalman, k) * 10.0 ** float(x) for k, x in zip(q, row[3:], strict=True)
        }
        out.append(
            dataclasses.replace(
                base,
                horizon=round(float(row[0])),
                eta=float(row[1]),
                mu=float(10.0 ** row[2]),
                kalman=dataclasses.replace(base.kalman, **noise),
            )
        )
    return out


def _evaluate_plants(plants: Sequence[PlantConfig], *args: Any, **kwargs: Any) -> list[Run]:
    """:func:`~rackfeeder.tuning.study.evaluate` on each plant, runs concatenated."""
    return [r for pl in plants for r in evaluate(*args, plant=pl, **kwargs)]


def tune(
    nominal: Params,
    box: Mapping[str, tuple[float, float]],
    scenarios: Mapping[str, Trajectory] | None = None,
    *,
    limits: Limits | None = None,
    base: ControllerConfig | None = None,
    adaptive: bool = False,
    adaptation: AdaptationSettings | None = None,
    horizon: tuple[int, int] | None = None,
    eta: tuple[float, float] = (0.1, 1.0),
    log10_mu: tuple[float, float] = (-9.0, -3.0),
    budget: int = 16,
    train_samples: int = 4,
    train_seed: int = 0,
    train_seeds: Sequence[int] = (0,),
    test_samples: int = 8,
    test_seed: int = 1,
    test_seeds: Sequence[int] = (1, 2),
    plant: PlantConfig = RIG_PLANT,
    plants: Sequence[PlantConfig] | None = None,
    observer_noise: bool = False,
    log10_q: float = 1.0,
    disturbance: bool = False,
    rest_horizons: Sequence[float] = (),
    rest_deflections: Sequence[float] = (),
    bounds: Bounds | None = None,
    backend: Backend = "processes",
    workers: int | None = None,
) -> TuneResult:
    """Chooses M, eta and mu for ``nominal`` over ``box`` (factors of the nominal values).

    ``scenarios`` default to :func:`rackfeeder.tuning.study.machine_scenarios`
    for ``limits`` (default ``Limits.paper()``); ``base`` (default
    :func:`~rackfeeder.tuning.study.machine_controller`) is candidate 0 and
    gives every setting not searched; ``adaptive`` switches the online
    cage-mass adaptation on in every candidate (``adaptation``: with these
    settings instead of the base's); ``horizon`` defaults to 0.25-0.6 first-
    mode periods (kappa = 0.5) in samples; ``bounds`` to
    ``Bounds.for_machine(nominal, limits)``. ``plants`` (default ``[plant]``):
    the plant settings every candidate is trained and held out on (e.g. the
    truth plant with N = 3 and with N = 6 Ritz functions); ``observer_noise``
    also searches the Kalman process noise levels (:data:`OBSERVER_NOISE`)
    within a factor ``10**log10_q`` of the base's; ``disturbance`` scores the
    Fig. 8 case (:func:`~rackfeeder.tuning.study.fig8`, ``bounds.fig8_*``) on
    the same points, seeds and plants too. ``rest_horizons``: shares of M in
    (0, 1); every candidate is also tried with each as its
    ``rest_horizon`` (the shorter horizon deep in a rest, for Fig. 8);
    ``rest_deflections``: shares of ``bounds.fig8_v_1`` in (0, 1); every
    candidate with a rest horizon is also tried with each times
    ``bounds.fig8_v_1`` as its ``rest_deflection`` (the rest horizon only
    while the beam is deflected), so the candidates number
    ``budget * (1 + len(rest_horizons) * (1 + len(rest_deflections)))``.
    Deterministic for given seeds.
    """
    from rackfeeder import model

    limits = limits if limits is not None else Limits.paper()
    if train_seed == test_seed or set(train_seeds) & set(test_seeds):
        raise ValueError(
            "tune: the held-out points and noise seeds must differ from the training ones "
            f"(train_seed {train_seed}, test_seed {test_seed}, "
            f"train_seeds {list(train_seeds)}, test_seeds {list(test_seeds)})"
        )
    if budget < 1:
        raise ValueError(f"budget = {budget!r}: expected at least 1 candidate")
    base = base if base is not None else study.machine_controller(nominal, limits)
    if adaptation is not None:
        base = dataclasses.replace(base, adaptation=adaptation)
    if adaptive:
        base = dataclasses.replace(
            base, adaptation=dataclasses.replace(base.adaptation, enabled=True)
        )
    trajectories = (
        dict(scenarios) if scenarios is not None else study.machine_scenarios(nominal, limits)
    )
    bounds = bounds if bounds is not None else Bounds.for_machine(nominal, limits)
    if horizon is None:
        period = 1.0 / model.first_mode(nominal, 0.5)[0]
        horizon = (round(0.25 * period / base.ts), round(0.6 * period / base.ts))
    plant_list = list(plants) if plants is not None else [plant]
    if not plant_list:
        raise ValueError("tune: plants is empty: expected at least one PlantConfig")
    if not (math.isfinite(log10_q) and log10_q > 0.0):
        raise ValueError(f"tune: log10_q = {log10_q!r}: expected a finite value > 0")
    for share in rest_horizons:
        if not (math.isfinite(share) and 0.0 < share < 1.0):
            raise ValueError(f"tune: rest_horizons: {share!r} is not a share of M in (0, 1)")
    for share in rest_deflections:
        if not (math.isfinite(share) and 0.0 < share < 1.0):
            raise ValueError(
                f"tune: rest_deflections: {share!r} is not a share of bounds.fig8_v_1 in (0, 1)"
            )
    train = points(box, "train", samples=train_samples, seed=train_seed)
    scored: list[Candidate] = []
    q_span = log10_q if observer_noise else None
    pool: dict[str, Any] = {"backend": backend, "workers": workers}
    candidates = _candidates(base, horizon, eta, log10_mu, budget, train_seed, q_span)
    rests = [
        dataclasses.replace(c, rest_horizon=max(1, round(share * c.horizon)))
        for share in rest_horizons
        for c in candidates
    ]
    candidates += rests
    candidates += [
        dataclasses.replace(c, rest_deflection=share * bounds.fig8_v_1)
        for share in rest_deflections
        for c in rests
    ]
    for c in candidates:
        runs = _evaluate_plants(
            plant_list,
            nominal,
            c,
            train,
            trajectories,
            train_seeds,
            bounds,
            backend=backend,
            workers=workers,
        )
        scores = [r.verdict.score for r in runs]
        if disturbance:
            scores += [
                d.score
                for pl in plant_list
                for d in fig8(nominal, c, train, train_seeds, bounds, plant=pl, **pool)
            ]
        scored.append(Candidate(c, max(scores), statistics.median(scores)))
    best = min(scored, key=lambda c: (c.worst_score, c.median_score))
    held_pts = held_out_points(box, samples=test_samples, seed=test_seed)
    held = _evaluate_plants(
        plant_list,
        nominal,
        best.controller,
        held_pts,
        trajectories,
        test_seeds,
        bounds,
        backend=backend,
        workers=workers,
    )
    held_fig8 = [
        d
        for pl in plant_list
        if disturbance
        for d in fig8(nominal, best.controller, held_pts, test_seeds, bounds, plant=pl, **pool)
    ]
    n_train = len(scored) * len(plant_list) * len(train) * len(trajectories) * len(train_seeds)
    return TuneResult(
        nominal,
        best.controller,
        scored,
        n_train,
        held,
        bounds,
        held_fig8,
        study.machine_trajectory(limits) if scenarios is None else "paper",
    )
