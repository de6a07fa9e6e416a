"""Running ``compare --peers``: training and held-out samples, tuning by
random search, the held-out rows, compute per cycle timed in Rust and the
fastest plan each row tracks (throughput)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import rackfeeder as rf
from rackfeeder import sweep
from rackfeeder.peers.space import BOX, LAWS, PLANT, candidates
from rackfeeder.results import MoveMetrics


@dataclass(frozen=True)
class Tuned:
    """A law's chosen settings, its training score [m] and how many candidates it had."""

    law: str
    controller: rf.ControllerConfig
    train_score: float
    candidates: int


def _cases(
    points: Sequence[sweep.Case], controllers: Sequence[rf.ControllerConfig]
) -> list[sweep.Case]:
    out: list[sweep.Case] = []
    for c in controllers:
        for pt in points:
            out.append(dataclasses.replace(pt, case_id=len(out), controller=c))
    return out


def _score(rows: Sequence[Mapping[str, Any]]) -> float:
    """The worst max |e_y| in motion over the runs (inf if one failed or diverged)."""
    worst = 0.0
    for r in rows:
        v = r.get("max_abs_e_y_motion")
        if r.get("error") or v is None or not math.isfinite(v):
            return math.inf
        worst = max(worst, v)
    return worst


def _run(cases: Sequence[sweep.Case], backend: str) -> list[dict[str, Any]]:
    return sweep.run(cases, backend=backend, progress=False).to_pylist()  # type: ignore[arg-type]


def tune(
    law: str,
    train: Sequence[sweep.Case],
    budget: int,
    backend: str = "serial",
    seed: int = 0,
    v_S_max: float | None = None,
    weak_observer: bool = False,
) -> Tuned:
    """The candidate of ``law`` with the best training score."""
    cands = candidates(law, budget, seed, v_S_max, weak_observer)
    rows = _run(_cases(train, cands), backend)
    n = len(train)
    scores = [_score(rows[i * n : (i + 1) * n]) for i in range(len(cands))]
    best = int(np.argmin(scores))
    return Tuned(law, cands[best], scores[best], len(cands))


def samples(
    p: rf.Params,
    n_train: int,
    n_test: int,
    scenario: str | rf.Trajectory = "paper",
) -> tuple[list[sweep.Case], list[sweep.Case]]:
    """Training points (interior, noise seed 0) and held-out points (the box's
    corners plus other interior points, noise seeds 1 and 2)."""
    train = sweep.box(
        p, BOX, corners=False, samples=n_train, seed=1, seeds=[0], plant=PLANT, scenario=scenario
    )
    test = sweep.box(
        p, BOX, corners=True, samples=n_test, seed=2, seeds=[1, 2], plant=PLANT, scenario=scenario
    )
    return train, test


MOVE_COLUMNS = [f.name for f in dataclasses.fields(MoveMetrics) if f.name != "index"]


def held_out_rows(
    tuned: Sequence[Tuned], test: Sequence[sweep.Case], backend: str = "serial"
) -> list[dict[str, Any]]:
    """One row per controller x case x seed x move on the held-out points."""
    out = []
    rows = _run(_cases(test, [t.controller for t in tuned]), backend)
    n = len(test)
    for i, t in enumerate(tuned):
        for case, r in zip(test, rows[i * n : (i + 1) * n], strict=True):
            base = {
                "controller": t.law,
                "case": case.case_id,
                "seed": case.seed,
                "saturated": r.get("saturated"),
            }
            base.update({f"factor.{k}": v for k, v in case.factors.items()})
            if r.get("error"):
                out.append({**base, "move": -1, "error": r["error"]})
                continue
            for m in r["moves"]:
                figures = {k: m[k] for k in MOVE_COLUMNS}
                # Positioned: from the move's start until |e_y| stays below 0.1 mm.
                figures["time_to_settled"] = m["duration"] + m["settling_time"]
                out.append({**base, "move": m["index"], **figures})
    return out


#: The parts of a cycle timed in Rust: (SimResult.cycle_time_percentiles part, heading).
TIMED = [("estimator", "estimator [us]"), ("controller", "law + vertical [us]")]


def timings(tuned: Sequence[Tuned], case: sweep.Case) -> dict[str, dict[str, dict[str, float]]]:
    """Compute per cycle of every row on one held-out ``case``, timed in Rust
    (``SimResult.estimator_time`` / ``controller_time``), the rows run one
    after another in this process: ``{law: {part: {"p50", "p99", "max"}}}`` [s]."""
    out = {}
    for t in tuned:
        res = rf.simulate(
            case.trajectory(),
            params=case.design_params(),
            plant_params=case.resolved_plant_params(),
            controller=t.controller,
            plant=case.plant,
            seed=case.seed,
        )
        out[t.law] = {part: res.cycle_time_percentiles(part) for part, _ in TIMED}  # type: ignore[arg-type]
    return out


def scaled_limits(limits: rf.Limits, speed: float) -> rf.Limits:
    """``limits`` for moves ``speed`` times faster: v, a, j scaled by speed,
    speed^2, speed^3, so every move's duration shrinks by exactly 1/speed."""
    d = limits.to_dict()
    power = {"v": 1, "a": 2, "j": 3}
    return rf.Limits(**{k: v * speed ** power[k[0]] for k, v in d.items()})


def replanned(traj: rf.Trajectory, speed: float, dwell: float = 1.0) -> rf.Trajectory:
    """``traj``'s waypoints planned ``speed`` times faster (``dwell`` s dwells)."""
    moves = traj.moves
    if not moves:
        raise ValueError("the scenario has no planned moves")
    limits = traj.limits if traj.limits is not None else rf.Limits.paper()
    waypoints = [m.start for m in moves] + [moves[-1].end]
    return rf.plan_moves(waypoints, limits=scaled_limits(limits, speed), dwell=dwell, ts=traj.ts)


#: The speed factors :func:`throughput` tries by default.
SPEEDS: tuple[float, ...] = (0.6, 0.7, 0.85, 1.0, 1.15, 1.3, 1.5, 1.75, 2.0)


@dataclass(frozen=True)
class Throughput:
    """The fastest plan a row tracks within ``threshold`` [m] of max |e_y| on
    every held-out point: its ``speed`` factor (1 = the scenario as planned;
    ``None`` if no speed tried passes), the moves' total ``move_time`` [s] then
    (a shaper's added time included), and the slower speeds that failed."""

    law: str
    threshold: float
    speed: float | None
    move_time: float | None
    failed_below: tuple[float, ...] = ()


def throughput(
    tuned: Sequence[Tuned],
    test: Sequence[sweep.Case],
    threshold: float,
    speeds: Sequence[float] = SPEEDS,
    backend: str = "serial",
) -> list[Throughput]:
    """Per row, the largest of ``speeds`` at which every held-out point keeps
    max |e_y| in motion <= ``threshold`` [m] (the tuning score), scored against
    the row's own (shaped) plan; every speed is tried."""
    out = []
    base = test[0].trajectory()
    for t in tuned:
        passed: dict[float, float] = {}
        for speed in sorted(speeds):
            traj = replanned(base, speed)
            cases = [dataclasses.replace(c, scenario=traj) for c in test]
            rows = _run(_cases(cases, [t.controller]), backend)
            if _score(rows) <= threshold:
                passed[speed] = float(sum(m["duration"] for m in rows[0]["moves"]))
        best = max(passed, default=None)
        failed = tuple(
            s for s in sorted(speeds) if best is not None and s < best and s not in passed
        )
        out.append(Throughput(t.law, threshold, best, passed.get(best) if best else None, failed))
    return out


def run_peers(
    p: rf.Params | None = None,
    *,
    budget: int = 8,
    n_train: int = 4,
    n_test: int = 4,
    scenario: str | rf.Trajectory = "paper",
    laws: Sequence[str] = LAWS,
    backend: str = "serial",
    progress: Callable[[str], None] | None = None,
    v_S_max: float | None = None,
    weak_observer: bool = False,
) -> tuple[list[Tuned], list[dict[str, Any]]]:
    """Tunes each law on the training sample and scores it on the held-out points;
    ``v_S_max`` lowers the carriage limit for every row (bounds that bind);
    ``weak_observer`` runs every row on the one-mode Kalman filter (ablation)."""
    p = p if p is not None else rf.Params.lab_rig()
    train, test = samples(p, n_train, n_test, scenario)
    tuned = []
    for law in laws:
        if progress:
            progress(f"tuning {law} ({budget} candidates x {len(train)} training runs)")
        tuned.append(
            tune(law, train, budget, backend, v_S_max=v_S_max, weak_observer=weak_observer)
        )
    if progress:
        progress(f"scoring on {len(test)} held-out runs per law")
    return tuned, held_out_rows(tuned, test, backend)
