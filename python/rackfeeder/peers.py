"""``rackfeeder compare --peers``: every horizontal law at its best, on one path.

Each row runs inside the Rust control loop with the robust preset's
estimator (three-mode Kalman observer, input-disturbance state, delay
compensation), design model (energy-consistent m22), reference (u_d, x_d,
blended target) and vertical channel (16); only ``controller.law`` and that
law's own knobs differ (:data:`SPACES`).

Tuning is the same for every law: random search with the same number of
candidates (``budget``; the law's defaults are candidate 0) on a training
sample of the mismatch box (:data:`BOX`, noise seed 0), scored by the worst
max |e_y| in motion over that sample (against each row's own plan: the
``zvd`` row follows the ZVD-shaped plan, whose moves arrive later). The
chosen settings are then scored on held-out points (the box's corners plus
fresh interior points, other noise seeds) that no candidate was tuned on. The
feedforward row has no knob.

Output: ``DIR/results.csv``, one row per controller x case x seed x move
with :class:`rackfeeder.results.MoveMetrics` figures (SI units; ``duration`` is
the move time incl. a shaper's ``added_time``) and ``time_to_settled``, and
``DIR/report.md``, the held-out median and worst per controller, the compute
per cycle of every row timed in Rust (:func:`timings`) and, on request, the
fastest plan each row tracks within a threshold (:func:`throughput`), and
``DIR/report.json``, the rest of report.md's data (the command, each row's
candidates, training score and chosen knobs, the training points, timings,
throughput). :func:`load` reads a DIR back; :func:`write_tables` puts its
tables into markdown files between marker comments (README.md,
docs/comparison.md: ``<!-- peers-table:begin -->`` ... ``<!-- peers-table:end -->``
and the names in :data:`BLOCKS`).
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol, cast

import numpy as np

import rackfeeder as rf
from rackfeeder import sweep
from rackfeeder.results import MoveMetrics

#: The mismatch box of the comparison: plant parameter factors of ``lab_rig``.
BOX: dict[str, tuple[float, float]] = {"m_K": (0.75, 1.25), "E": (0.95, 1.05), "T_1y": (0.9, 1.1)}
#: The simulated plant: truth model, rig sensor noise, one sample of delay.
PLANT = rf.PlantConfig(kind="truth", modes=3, noise=True, delay_steps=1)

Law = Literal["mpc", "lqr_preview", "flatness", "feedforward_only", "qp_mpc"]

#: A knob: (section or "" for a top-level key, field, low, high, log-uniform?, integer?).
Knob = tuple[str, str, float, float, bool, bool]

#: The knobs each law is tuned over (the same tuner and budget for every law).
SPACES: dict[str, list[Knob]] = {
    "mpc": [
        ("", "horizon", 25, 60, False, True),
        ("", "eta", 0.1, 1.0, False, False),
        ("", "mu", 1e-8, 1e-4, True, False),
    ],
    "lqr_preview": [
        ("lqr", "q_y_S", 1e4, 1e8, True, False),
        ("lqr", "q_v_1", 1e4, 1e9, True, False),
        ("lqr", "q_y_S_dot", 1e1, 1e5, True, False),
        ("lqr", "q_v_1_dot", 1e1, 1e5, True, False),
        ("lqr", "r", 1e0, 1e4, True, False),
    ],
    "flatness": [
        ("flatness", "k_p", 2.0, 40.0, True, False),
        ("flatness", "k_i", 0.0, 60.0, False, False),
        ("flatness", "k_v1", 0.0, 2.0, False, False),
    ],
    "feedforward_only": [],
}
#: Our MPC with hard bounds (active-set passes in the N x N system) at the
#: carriage limit: a row of its own, tuned over the MPC's knobs.
SPACES["mpc_active_set"] = SPACES["mpc"]
#: QP-MPC (hard bounds |v_S| <= v_S_max over the horizon, Clarabel): the LQR's
#: weights and the horizon.
SPACES["qp_mpc"] = [("", "horizon", 25, 60, False, True), *SPACES["lqr_preview"]]
#: Input shaping as industry does it: the plan ZVD-shaped on the design
#: model's first mode at the move's end height, taken as the carriage's
#: reference with the drive-lag feedforward (v = y' + T_1y y''), and a PI
#: position loop on the (delay-compensated) carriage position; no gauge.
SPACES["zvd"] = SPACES["flatness"][:2]


#: The rows of the default comparison, in table order.
LAWS: tuple[str, ...] = ("mpc", "lqr_preview", "qp_mpc", "flatness", "zvd", "feedforward_only")


@dataclass(frozen=True)
class Tuned:
    """A law's chosen settings, its training score [m] and how many candidates it had."""

    law: str
    controller: rf.ControllerConfig
    train_score: float
    candidates: int


def _draw(
    base: rf.ControllerConfig, knobs: Sequence[Knob], rng: np.random.Generator
) -> rf.ControllerConfig:
    changes: dict[str, Any] = {}
    subs: dict[str, dict[str, Any]] = {}
    for section, name, lo, hi, log, integer in knobs:
        u = rng.uniform()
        v = (
            math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo)))
            if log
            else lo + u * (hi - lo)
        )
        value: Any = int(round(v)) if integer else float(v)
        if section:
            subs.setdefault(section, {})[name] = value
        else:
            changes[name] = value
    for section, values in subs.items():
        changes[section] = dataclasses.replace(getattr(base, section), **values)
    return dataclasses.replace(base, **changes)


#: The "weak observer" ablation: the one-mode Kalman filter (disturbance state
#: and delay compensation, but the gauge read as mode 1 alone).
WEAK_OBSERVER: Literal["kalman"] = "kalman"


def base_config(
    law: str, v_S_max: float | None = None, weak_observer: bool = False
) -> rf.ControllerConfig:
    """The robust preset with ``law``; with ``v_S_max`` the carriage limit
    lowered for every law, and for the MPC also its penalty bounds (40)-(41);
    ``weak_observer`` swaps in :data:`WEAK_OBSERVER` for every law (an ablation).
    ``"mpc_active_set"`` is the MPC with hard bounds at the carriage limit;
    ``"zvd"`` the flatness law's PI on the ZVD-shaped carriage plan."""
    if law == "zvd":
        pi = base_config("flatness", v_S_max, weak_observer)
        return dataclasses.replace(pi, shaper="zvd", shaper_kappa="end")
    if law == "mpc_active_set":
        mpc = base_config("mpc", v_S_max, weak_observer)
        return dataclasses.replace(mpc, bounds="active_set", u_min=-mpc.v_S_max, u_max=mpc.v_S_max)
    base = dataclasses.replace(rf.ControllerConfig.robust(), law=cast(Law, law))
    if weak_observer:
        base = dataclasses.replace(base, observer=WEAK_OBSERVER)
    if v_S_max is None:
        return base
    base = dataclasses.replace(base, v_S_max=v_S_max)
    if law == "mpc":
        base = dataclasses.replace(base, u_min=-v_S_max, u_max=v_S_max)
    return base


def candidates(
    law: str,
    budget: int,
    seed: int = 0,
    v_S_max: float | None = None,
    weak_observer: bool = False,
) -> list[rf.ControllerConfig]:
    """``budget`` settings of ``law`` on :func:`base_config`: its defaults, then
    random draws from :data:`SPACES` (one candidate if the law has no knob)."""
    base = base_config(law, v_S_max, weak_observer)
    knobs = SPACES[law]
    if not knobs:
        return [base]
    rng = np.random.default_rng([seed, sorted(SPACES).index(law)])
    return [base] + [_draw(base, knobs, rng) for _ in range(budget - 1)]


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


def throughput_table(results: Sequence[Throughput], base_time: float) -> str:
    """Markdown: the fastest admissible plan per row against the unshaped plan's
    move time ``base_time`` [s] at speed 1."""
    lines = [
        "| controller | fastest speed factor | total move time [s] | vs the plan at speed 1 |",
        "|---|---|---|---|",
    ]
    for r in results:
        if r.speed is None or r.move_time is None:
            lines.append(f"| {r.law} | none within {1e3 * r.threshold:.1f} mm | — | — |")
            continue
        failed = (
            " (fails at " + ", ".join(f"{s:.2f}" for s in r.failed_below) + ")"
            if r.failed_below
            else ""
        )
        lines.append(
            f"| {r.law} | {r.speed:.2f}{failed} | {r.move_time:.3f} | "
            f"{100 * (r.move_time / base_time - 1):+.0f} % |"
        )
    return "\n".join(lines) + "\n"


def write_csv(rows: Sequence[Mapping[str, Any]], path: Path) -> Path:
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    return path


#: Summary columns: (column of :func:`held_out_rows`, heading, scale).
SUMMARY = [
    ("duration", "move time [s]", 1.0),
    ("added_time", "added by shaper [s]", 1.0),
    ("time_to_settled", "start to settled [s]", 1.0),
    ("max_abs_e_y", "max\\|e_y\\| [mm]", 1e3),
    ("rms_e_y", "rms e_y [mm]", 1e3),
    ("max_abs_e_y_rest", "max\\|e_y\\| rest [mm]", 1e3),
    ("residual_v_1", "max\\|v_1\\| rest [mm]", 1e3),
    ("settling_time", "settling [s]", 1.0),
    ("max_abs_u_y", "max\\|v_S\\| [m/s]", 1.0),
    ("saturated", "limited cycles per run", 1.0),
]


def _fmt(v: float) -> str:
    """A figure, or "never" for the settling time of a move that never settles."""
    return f"{v:.3f}" if math.isfinite(v) else "never"


class Scored(Protocol):
    """What a table needs of a row's tuning (:class:`Tuned`, :class:`LawRecord`)."""

    @property
    def law(self) -> str: ...
    @property
    def candidates(self) -> int: ...
    @property
    def train_score(self) -> float: ...


def summary_table(
    tuned: Sequence[Scored],
    rows: Sequence[Mapping[str, Any]],
    times: Mapping[str, Mapping[str, Mapping[str, float]]] | None = None,
) -> str:
    """Median / worst over the held-out moves per controller (markdown); with
    ``times`` (:func:`timings`) the compute per cycle, p50 / p99 / worst."""
    head = "| controller | candidates | train score [mm] | " + " | ".join(
        f"{h} median / worst" for _, h, _ in SUMMARY
    )
    if times is not None:
        head += " | " + " | ".join(f"{h} p50 / p99 / worst" for _, h in TIMED)
    n_cols = 3 + len(SUMMARY) + (len(TIMED) if times is not None else 0)
    lines = [head + " |", "|" + "---|" * n_cols]
    for t in tuned:
        mine = [r for r in rows if r["controller"] == t.law]
        failed = sum(1 for r in mine if r.get("error"))
        cells = [t.law, str(t.candidates), f"{1e3 * t.train_score:.3f}"]
        for key, _, scale in SUMMARY:
            v = np.array([r[key] for r in mine if not r.get("error")], dtype=float)
            if v.size == 0:
                cells.append("—")
                continue
            med, worst = np.nanmedian(v) * scale, np.max(v) * scale
            cells.append(f"{_fmt(med)} / {_fmt(worst)}")
        if times is not None:
            for part, _ in TIMED:
                c = times[t.law][part]
                cells.append(" / ".join(f"{1e6 * c[q]:.2f}" for q in ("p50", "p99", "max")))
        if failed:
            cells[0] += f" ({failed} runs failed)"
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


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


def figure(tuned: Sequence[Scored], rows: Sequence[Mapping[str, Any]], path: Path) -> Path | None:
    """Box plots of the held-out per-move max |e_y| and RMS e_y per controller
    (``None`` without matplotlib)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, (key, label) in zip(
        axes,
        [("max_abs_e_y", "max |e_y| per move [mm]"), ("rms_e_y", "RMS e_y per move [mm]")],
        strict=True,
    ):
        data = [
            [1e3 * r[key] for r in rows if r["controller"] == t.law and not r.get("error")]
            for t in tuned
        ]
        ax.boxplot(data, tick_labels=[t.law for t in tuned])
        ax.set_ylabel(label)
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
        ax.tick_params(axis="x", labelrotation=20)
    fig.suptitle("held-out points of the mismatch box, per move")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


@dataclass(frozen=True)
class LawRecord:
    """A row's tuning as ``report.json`` stores it: the law, how many candidates
    it had (its tuning budget), its training score [m] and its chosen knobs
    (``"section.field"`` or ``"field"`` of :data:`SPACES`: value)."""

    law: str
    candidates: int
    train_score: float
    settings: dict[str, float]

    @classmethod
    def of(cls, t: Tuned) -> LawRecord:
        def value(sec: str, name: str) -> float:
            return float(getattr(getattr(t.controller, sec) if sec else t.controller, name))

        settings = {
            f"{sec}.{name}" if sec else name: value(sec, name)
            for sec, name, *_ in SPACES.get(t.law, [])
        }
        return cls(t.law, t.candidates, t.train_score, settings)


@dataclass(frozen=True)
class Report:
    """A ``compare --peers`` folder read back by :func:`load`: the command, each
    row's tuning, the held-out rows of ``results.csv`` (numbers parsed), the
    training points (``case``, ``seed``, ``factors``), the timings
    (:func:`timings`), the throughput (:func:`throughput` and the plan's move
    time at speed 1 [s]) with the speeds tried, and the run's wall time [s]."""

    cmd: str
    laws: list[LawRecord]
    rows: list[dict[str, Any]]
    train: list[dict[str, Any]]
    note: str = ""
    times: dict[str, dict[str, dict[str, float]]] | None = None
    speed: tuple[list[Throughput], float] | None = None
    speeds: tuple[float, ...] = SPEEDS
    seconds: float | None = None


def _cell(text: str) -> Any:
    """A results.csv cell: int, float, str, or None for an empty cell."""
    if text == "":
        return None
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def load(out: Path) -> Report:
    """Reads ``out/results.csv`` and ``out/report.json`` (written by :func:`write_report`)."""
    out = Path(out)
    path = out / "report.json"
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: {e.msg} at line {e.lineno} column {e.colno}") from None
    with (out / "results.csv").open(newline="") as f:
        rows = [{k: _cell(v) for k, v in r.items()} for r in csv.DictReader(f)]
    try:
        speed = None
        if data["throughput"] is not None:
            found = [
                Throughput(**{**r, "failed_below": tuple(r["failed_below"])})
                for r in data["throughput"]["rows"]
            ]
            speed = (found, float(data["throughput"]["base_time"]))
        return Report(
            cmd=data["cmd"],
            laws=[LawRecord(**r) for r in data["laws"]],
            rows=rows,
            train=data["train"],
            note=data["note"],
            times=data["times"],
            speed=speed,
            speeds=tuple(data["throughput"]["speeds"]) if speed else SPEEDS,
            seconds=data["seconds"],
        )
    except (KeyError, TypeError) as e:
        raise ValueError(f"{path}: missing or malformed entry {e}") from None


def write_report(
    out: Path,
    tuned: Sequence[Tuned],
    rows: Sequence[Mapping[str, Any]],
    cmd: str,
    note: str = "",
    times: Mapping[str, Mapping[str, Mapping[str, float]]] | None = None,
    speed: tuple[Sequence[Throughput], float] | None = None,
    train: Sequence[sweep.Case] = (),
    seconds: float | None = None,
    speeds: Sequence[float] = SPEEDS,
) -> Path:
    """``out/results.csv``, ``out/report.json`` and ``out/report.md`` (made from
    the first two as read back by :func:`load`); returns the report's path.
    ``times``: :func:`timings`; ``speed``: :func:`throughput` and the plan's
    move time at speed 1 [s], ``speeds`` the factors it tried; ``train``: the
    training points; ``seconds``: the run's wall time."""
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / "results.csv")
    data = {
        "cmd": cmd,
        "note": note,
        "seconds": seconds,
        "box": BOX,
        "laws": [dataclasses.asdict(LawRecord.of(t)) for t in tuned],
        "train": [{"case": c.case_id, "seed": c.seed, "factors": dict(c.factors)} for c in train],
        "times": times,
        "throughput": None
        if speed is None
        else {
            "base_time": speed[1],
            "speeds": list(speeds),
            "rows": [dataclasses.asdict(r) for r in speed[0]],
        },
    }
    (out / "report.json").write_text(json.dumps(data, indent=1) + "\n")
    report = load(out)
    fig = figure(report.laws, report.rows, out / "peers_e_y.png")
    path = out / "report.md"
    path.write_text(report_markdown(report, fig))
    return path


def report_markdown(report: Report, fig: Path | None = None) -> str:
    """The text of ``report.md``: the summary table, timings, throughput, settings."""
    settings = "\n".join(
        f"- `{r.law}`: " + ", ".join(f"{k} = {v:.4g}" for k, v in r.settings.items())
        for r in report.laws
        if r.settings
    )
    speed = report.speed
    return (
        "# rackfeeder compare --peers\n\n"
        f"`{report.cmd}`\n\n"
        "Every row: the robust preset's estimator, design model, reference and vertical "
        "channel in the Rust loop; only the horizontal law differs (and for `zvd` the "
        "plan: ZVD-shaped, scored against itself). Tuned by the same "
        "random search with the same budget on a training sample of the box "
        f"{BOX} (noise seed 0), scored on held-out points (corners + fresh interior "
        "points, noise seeds 1 and 2), per move.\n\n"
        + (f"**{report.note}**\n\n" if report.note else "")
        + summary_table(report.laws, report.rows, report.times)
        + (
            "\nCompute per cycle timed in Rust on one held-out case, the rows one after "
            "another in one process (estimator = observer update and input record; "
            "law + vertical = the horizontal law and eq. (16)).\n"
            if report.times is not None
            else ""
        )
        + (
            "\nThroughput: the plan's waypoints replanned at speed s (v, a, j scaled by "
            f"s, s^2, s^3; s in {min(report.speeds)} ... {max(report.speeds)}), the fastest "
            "s at which every held-out point "
            f"keeps max |e_y| in motion <= {1e3 * speed[0][0].threshold:.1f} mm against the "
            "row's own plan:\n\n" + throughput_table(*speed)
            if speed is not None and speed[0]
            else ""
        )
        + "\nChosen settings:\n\n"
        + settings
        + "\n\nPer-move figures: results.csv.\n"
        + (f"\n![{fig.stem}]({fig.name})\n" if fig is not None else "")
    )


#: The compact table's columns: (results.csv column, heading, scale, bold the best?).
COMPACT = [
    ("max_abs_e_y", "max\\|e_y\\| [mm]", 1e3, True),
    ("rms_e_y", "rms e_y [mm]", 1e3, True),
    ("max_abs_e_y_rest", "max\\|e_y\\| rest [mm]", 1e3, True),
    ("residual_v_1", "max\\|v_1\\| rest [mm]", 1e3, True),
    ("time_to_settled", "start to settled [s]", 1.0, True),
    ("max_abs_u_y", "peak \\|v_S\\| [m/s]", 1.0, False),
]


def _short(v: float) -> str:
    """Three significant digits (three decimals below 1), "never" for inf."""
    if not math.isfinite(v):
        return "never"
    digits = 3 if abs(v) < 1 else 2 if abs(v) < 10 else 1 if abs(v) < 100 else 0
    return f"{v:.{digits}f}"


def _median_worst(rows: Sequence[Mapping[str, Any]], key: str) -> tuple[float, float] | None:
    v = np.array([r[key] for r in rows if not r.get("error")], dtype=float)
    return None if v.size == 0 else (float(np.nanmedian(v)), float(np.max(v)))


def _bold_best(cells: list[list[str]], values: list[float | None]) -> None:
    """Bolds ``cells[i][0]`` where ``values[i]`` is the smallest (ties too), unless all equal."""
    shown = [c[0] for c in cells]
    finite = [v for v in values if v is not None]
    if not finite or len(set(shown)) == 1:
        return
    best = min(finite)
    for c, v in zip(cells, values, strict=True):
        if v is not None and _short(v) == _short(best):
            c[0] = f"**{c[0]}**"


def _budget(report: Report) -> str:
    """The tuning budget in words: 24 candidates per law (`feedforward_only`: 1, no knob)."""
    counts = [r.candidates for r in report.laws]
    common = max(set(counts), key=counts.count)
    rest = [
        f"`{r.law}`: {r.candidates}" + (", no knob" if not r.settings else "")
        for r in report.laws
        if r.candidates != common
    ]
    return f"{common} candidates per law" + (f" ({'; '.join(rest)})" if rest else "")


def _command(report: Report) -> str:
    """The report's command with its output folder shown as DIR."""
    return re.sub(r"--out \S+", "--out DIR", report.cmd)


def _runs(report: Report) -> int:
    """Held-out runs per law (case x seed)."""
    first = report.laws[0].law
    return len({(r["case"], r["seed"]) for r in report.rows if r["controller"] == first})


def _speed_cell(t: Throughput, base_time: float, speeds: Sequence[float]) -> str:
    if t.speed is None or t.move_time is None:
        return f"none of {min(speeds):.2f}×–{max(speeds):.2f}×"
    failed = (
        "; fails at " + ", ".join(f"{s:.2f}×" for s in t.failed_below) if t.failed_below else ""
    )
    return f"{t.speed:.2f}× ({100 * (t.move_time / base_time - 1):+.0f} %{failed})"


def compact_table(report: Report) -> str:
    """The README's table: per law its tuning budget and the held-out median /
    worst of the :data:`COMPACT` figures per move, the move time (with a
    shaper's added time), the compute per cycle and the fastest plan, with a
    caption naming the command; the best median and worst per column in bold."""
    mm = None if report.speed is None else 1e3 * report.speed[0][0].threshold
    limited = any((r.get("saturated") or 0) > 0 for r in report.rows)
    head = ["law", "candidates", "move time [s] (added by shaper)"]
    head += [h for _, h, _, _ in COMPACT]
    head += ["limited cycles per run"] if limited else []
    head += ["estimator / law [µs] p50 (p99)"] if report.times is not None else []
    head += [f"fastest plan within {mm:.1f} mm"] if mm is not None else []
    body: list[list[str]] = []
    mine = {r.law: [row for row in report.rows if row["controller"] == r.law] for r in report.laws}
    for r in report.laws:
        cells = [f"`{r.law}`", str(r.candidates)]
        d, a = _median_worst(mine[r.law], "duration"), _median_worst(mine[r.law], "added_time")
        if d is None or a is None:
            cells.append("—")
        else:
            cells.append(
                f"{d[0]:.3f} / {d[1]:.3f}" + (f" (+{a[0]:.3f} / +{a[1]:.3f})" if a[1] > 0 else "")
            )
        body.append(cells)
    for key, _, scale, best in COMPACT + ([("saturated", "", 1.0, False)] if limited else []):
        stats = [_median_worst(mine[r.law], key) for r in report.laws]
        for q in (0, 1):
            qs = [None if s is None else scale * s[q] for s in stats]
            parts = [["—" if v is None else _short(v)] for v in qs]
            if best:
                _bold_best(parts, qs)
            for cells, part in zip(body, parts, strict=True):
                cells.append(part[0] if q == 0 else f"{cells.pop()} / {part[0]}")
    if report.times is not None:
        for cells, r in zip(body, report.laws, strict=True):
            t = report.times[r.law]
            cells.append(
                " / ".join(
                    f"{1e6 * t[part]['p50']:.2f} ({1e6 * t[part]['p99']:.2f})" for part, _ in TIMED
                )
            )
    if report.speed is not None:
        found = {t.law: t for t in report.speed[0]}
        for cells, r in zip(body, report.laws, strict=True):
            cells.append(_speed_cell(found[r.law], report.speed[1], report.speeds))
    for cells, r in zip(body, report.laws, strict=True):
        failed = sum(1 for row in mine[r.law] if row.get("error"))
        if failed:
            cells[0] += f" ({failed} runs failed)"
    took = f", {report.seconds:.0f} s" if report.seconds is not None else ""
    caption = (
        f"`{_command(report)}`{took}: median / worst per move over {_runs(report)} held-out runs "
        f"per law, tuned on {len(report.train)} training point"
        + ("" if len(report.train) == 1 else "s")
        + f" with {_budget(report)}"
        + (
            "; compute per cycle timed in Rust for every row on one held-out case"
            if report.times is not None
            else ""
        )
        + (f"; {report.note}" if report.note else "")
        + ".\n\n"
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(c) + " |" for c in body]
    return caption + "\n".join(lines) + "\n"


def full_table(report: Report) -> str:
    """docs/comparison.md's table: report.md's summary table with its command."""
    took = f" ({report.seconds:.0f} s)" if report.seconds is not None else ""
    return (
        f"`{_command(report)}`{took}, held-out moves, median / worst"
        + (
            " (compute per cycle timed in Rust for every row, p50 / p99 / worst, µs)"
            if report.times is not None
            else ""
        )
        + ":\n\n"
        + summary_table(report.laws, report.rows, report.times)
    )


def throughput_block(report: Report) -> str:
    """The throughput table with its threshold (or a line saying the run had none)."""
    if report.speed is None or not report.speed[0]:
        return f"`{_command(report)}` measured no throughput (add `--throughput MM`).\n"
    mm = 1e3 * report.speed[0][0].threshold
    speeds = ", ".join(f"{s:g}" for s in report.speeds)
    caption = f"`{_command(report)}`, s ∈ {{{speeds}}}, threshold {mm:.1f} mm:\n\n"
    return caption + throughput_table(*report.speed)


#: The blocks :func:`write_tables` fills, by marker name
#: (``<!-- NAME:begin -->`` ... ``<!-- NAME:end -->``).
BLOCKS: dict[str, Callable[[Report], str]] = {
    "peers-table": compact_table,
    "peers-summary": full_table,
    "peers-throughput": throughput_block,
}

#: The files ``--write-tables`` fills when it names none.
TABLE_FILES = ("README.md", "docs/comparison.md")


def _block(text: str, _match: re.Match[str]) -> str:
    return text


def write_tables(
    report: Report, files: Sequence[Path | str] = TABLE_FILES, tag: str = ""
) -> list[Path]:
    """Replaces every :data:`BLOCKS` block in ``files`` with ``report``'s table
    (with ``tag`` the blocks ``NAME.TAG``, e.g. ``<!-- peers-table.bounds:begin -->``,
    so one file can hold the tables of several runs); a file without any such
    block, or with a begin marker and no end marker after it, is an error
    naming the file (and the marker's line)."""
    if tag and not re.fullmatch(r"[A-Za-z0-9_-]+", tag):
        raise ValueError(f"table tag {tag!r}: letters, digits, '-' and '_' only")
    done = []
    for name in files:
        path = Path(name)
        text = path.read_text()
        count = 0
        for block, make in BLOCKS.items():
            block = f"{block}.{tag}" if tag else block
            begin, end = f"<!-- {block}:begin -->", f"<!-- {block}:end -->"
            pattern = re.compile(re.escape(begin) + r"\n.*?" + re.escape(end), re.S)
            at = text.find(begin)
            if at >= 0 and not pattern.search(text, at):
                line = text.count("\n", 0, at) + 1
                raise ValueError(f"{path}:{line}: {begin} has no {end} after it")
            table = make(report)
            # A function as the replacement: the table's backslashes stay literal.
            text, n = pattern.subn(functools.partial(_block, f"{begin}\n{table}{end}"), text)
            count += n
        if count == 0:
            first = f"peers-table.{tag}" if tag else "peers-table"
            raise ValueError(f"{path}: no table block (<!-- {first}:begin --> ... :end -->)")
        path.write_text(text)
        done.append(path)
    return done


def cmd_peers(args: Any) -> int:
    """``rackfeeder compare --peers``: tune, score held out, write results.csv,
    report.json and report.md; with ``--write-tables`` also the tables into the
    markdown files named (:data:`TABLE_FILES` if none); ``--tables-only`` only
    that, from an existing ``--out`` folder."""
    import time

    from rackfeeder.compare import first_move

    files = getattr(args, "write_tables", None)
    if getattr(args, "tables_only", False):
        if files is None:
            raise ValueError("--tables-only needs --write-tables")
        tag = getattr(args, "tables_tag", "")
        for f in write_tables(load(Path(args.out)), files or TABLE_FILES, tag):
            print(f"wrote the tables of {args.out} into {f}")
        return 0
    p = rf.Params.from_toml(args.params) if getattr(args, "params", None) else rf.Params.lab_rig()
    scenario: str | rf.Trajectory = first_move(rf.scenarios.paper(p)) if args.quick else "paper"
    t0 = time.perf_counter()
    laws = list(LAWS)
    if args.v_S_max is not None:
        laws.insert(1, "mpc_active_set")
    tuned, rows = run_peers(
        p,
        laws=laws,
        budget=args.budget,
        v_S_max=args.v_S_max,
        weak_observer=args.weak_observer,
        n_train=args.train,
        n_test=args.test,
        scenario=scenario,
        backend=args.backend,
        progress=lambda s: print("  " + s, flush=True),
    )
    cmd = (
        "rackfeeder compare --peers"
        + (" --quick" if args.quick else "")
        + f" --budget {args.budget} --train {args.train} --test {args.test}"
        + (f" --v-S-max {args.v_S_max}" if args.v_S_max is not None else "")
        + (" --weak-observer" if args.weak_observer else "")
        + f" --out {args.out}"
    )
    note = (
        f"Ablation (weak observer): every row on observer = {WEAK_OBSERVER!r}, not the "
        "robust preset's modal Kalman observer."
        if args.weak_observer
        else ""
    )
    train, test = samples(p, args.train, args.test, scenario)
    print("  timing every row in Rust on one held-out case", flush=True)
    times = timings(tuned, test[0])
    speed = None
    if args.throughput is not None:
        print(f"  throughput: speeds until max |e_y| > {args.throughput} mm", flush=True)
        found = throughput(tuned, test, 1e-3 * args.throughput, backend=args.backend)
        base_time = float(sum(m.duration for m in test[0].trajectory().moves))
        speed = (found, base_time)
        cmd += f" --throughput {args.throughput}"
    seconds = time.perf_counter() - t0
    report = write_report(
        Path(args.out), tuned, rows, cmd, note, times, speed, train=train, seconds=seconds
    )
    print()
    print(summary_table(tuned, rows, times))
    if speed is not None:
        print(throughput_table(*speed))
    print(f"wrote {report}, report.json and results.csv ({seconds:.1f} s)")
    if files is not None:
        tag = getattr(args, "tables_tag", "")
        for f in write_tables(load(Path(args.out)), files or TABLE_FILES, tag):
            print(f"wrote the tables into {f}")
    return 0
