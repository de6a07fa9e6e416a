"""``rackfeeder compare --peers``: every horizontal law at its best, on one path.

Each row runs inside the Rust control loop with the robust preset's
estimator (three-mode Kalman observer, input-disturbance state, delay
compensation), design model (energy-consistent m22), reference (u_d, x_d,
blended target) and vertical channel (16); only ``controller.law`` and that
law's own knobs differ (:data:`SPACES`).

Tuning is the same for every law: random search with the same number of
candidates (``budget``; the law's defaults are candidate 0) on a training
sample of the mismatch box (:data:`BOX`, noise seed 0), scored by the worst
max |e_y| in motion over that sample. The chosen settings are then scored on
held-out points (the box's corners plus fresh interior points, other noise
seeds) that no candidate was tuned on. The feedforward row has no knob.

Output: ``DIR/results.csv``, one row per controller x case x seed x move
with :class:`rackfeeder.results.MoveMetrics` figures (SI units), and
``DIR/report.md``, the held-out median and worst per controller.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, cast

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
    ``"mpc_active_set"`` is the MPC with hard bounds at the carriage limit."""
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
                out.append({**base, "move": m["index"], **{k: m[k] for k in MOVE_COLUMNS}})
    return out


def write_csv(rows: Sequence[Mapping[str, Any]], path: Path) -> Path:
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    return path


#: Summary columns: (MoveMetrics field, heading, scale).
SUMMARY = [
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


def summary_table(tuned: Sequence[Tuned], rows: Sequence[Mapping[str, Any]]) -> str:
    """Median / worst over the held-out moves per controller (markdown)."""
    head = "| controller | candidates | train score [mm] | " + " | ".join(
        f"{h} median / worst" for _, h, _ in SUMMARY
    )
    lines = [head + " |", "|" + "---|" * (3 + len(SUMMARY))]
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
    laws: Sequence[str] = ("mpc", "lqr_preview", "qp_mpc", "flatness", "feedforward_only"),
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


def figure(tuned: Sequence[Tuned], rows: Sequence[Mapping[str, Any]], path: Path) -> Path | None:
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


def write_report(
    out: Path,
    tuned: Sequence[Tuned],
    rows: Sequence[Mapping[str, Any]],
    cmd: str,
    note: str = "",
) -> Path:
    """``out/results.csv`` and ``out/report.md``; returns the report's path."""
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / "results.csv")
    fig = figure(tuned, rows, out / "peers_e_y.png")
    settings = "\n".join(
        f"- `{t.law}`: "
        + ", ".join(
            f"{sec + '.' if sec else ''}{name} = "
            f"{getattr(getattr(t.controller, sec) if sec else t.controller, name):.4g}"
            for sec, name, *_ in SPACES[t.law]
        )
        for t in tuned
        if SPACES[t.law]
    )
    report = out / "report.md"
    report.write_text(
        "# rackfeeder compare --peers\n\n"
        f"`{cmd}`\n\n"
        "Every row: the robust preset's estimator, design model, reference and vertical "
        "channel in the Rust loop; only the horizontal law differs. Tuned by the same "
        "random search with the same budget on a training sample of the box "
        f"{BOX} (noise seed 0), scored on held-out points (corners + fresh interior "
        "points, noise seeds 1 and 2), per move.\n\n"
        + (f"**{note}**\n\n" if note else "")
        + summary_table(tuned, rows)
        + "\nChosen settings:\n\n"
        + settings
        + "\n\nPer-move figures: results.csv.\n"
        + (f"\n![{fig.stem}]({fig.name})\n" if fig is not None else "")
    )
    return report


def cmd_peers(args: Any) -> int:
    """``rackfeeder compare --peers``: tune, score held out, write results.csv + report.md."""
    import time

    from rackfeeder.compare import first_move

    p = rf.Params.from_toml(args.params) if getattr(args, "params", None) else rf.Params.lab_rig()
    scenario: str | rf.Trajectory = first_move(rf.scenarios.paper(p)) if args.quick else "paper"
    t0 = time.perf_counter()
    laws = ["mpc", "lqr_preview", "qp_mpc", "flatness", "feedforward_only"]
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
    report = write_report(Path(args.out), tuned, rows, cmd, note)
    print()
    print(summary_table(tuned, rows))
    print(f"wrote {report} and results.csv ({time.perf_counter() - t0:.1f} s)")
    return 0
