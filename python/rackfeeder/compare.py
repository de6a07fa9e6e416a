"""``rackfeeder compare``: our MPC against the controllers a control engineer would pick.

The case: the truth plant with N = 3 Ritz functions and plant
parameters m_K +25 %, T_1y +10 %, E -5 %, T_1x +10 % against the controllers'
``lab_rig``, sensor noise on, a measurement delay of one sample, the paper
scenario (``--quick``: its first move only). Side by side:

1. feedforward only (Python, :class:`~rackfeeder.baselines.FeedforwardOnly`);
2. the paper's MPC with measured positions and finite-difference velocities
   (``rf.simulate``, ``observer="finite_difference"``);
3. the MPC with Kalman observer and delay compensation (``rf.simulate``,
   ``observer="kalman"``);
4. a gain-scheduled discrete LQR with the same feedforward and desired states
   and a numpy Kalman filter (:class:`~rackfeeder.baselines.GainScheduledLqr`);
5. ZVD input shaping in the planner (``controller.shaper = "zvd"``: the plan
   shaped on the design model's first mode at each move's end height, taken as
   the carriage's reference with the drive-lag feedforward) with the flatness
   law's PI on the carriage, on controller 3d's estimator (``rf.simulate``),
   scored against its own shaped plan;
6. a condensed QP-MPC with hard bounds |v_S| <= 2.5 m/s solved by OSQP
   (:class:`~rackfeeder.baselines.OsqpMpc`).

1, 4, 6 step :class:`rackfeeder.Plant` from Python; 2, 3 and 5 are one Rust
call each. The metrics of every row are rf-control's (those of
:class:`rackfeeder.Metrics`; rest = from 0.5 s after a move ends until the next
starts, and before the first), evaluated on the recorded signals. The compute time per cycle
is ``time.perf_counter_ns`` around the controller call only (Python
baselines) or the Rust controller's own timing (2, 3). Deterministic for a seed
(apart from the compute times).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

import rackfeeder as rf
from rackfeeder._rackfeeder import _metrics
from rackfeeder.baselines.common import Reference

FloatArray = npt.NDArray[np.float64]

#: Settling time after a move before "rest" begins [s] (as rf-control's SETTLE).
SETTLE = 0.5
#: The MPC horizon M [samples] of every predictive controller in the comparison.
HORIZON = 35


class Controller(Protocol):
    name: str

    def command(self, k: int, meas: rf.Measurement) -> tuple[float, float]: ...


@dataclass(frozen=True)
class Case:
    """The plant of the comparison (defaults: the realistic case of docs/comparison.md)."""

    modes: int = 3
    noise: bool = True
    delay_steps: int = 1
    seed: int = 0
    m_K: float = 1.25
    T_1y: float = 1.10
    E: float = 0.95
    T_1x: float = 1.10

    def plant_params(self, p: rf.Params) -> rf.Params:
        """The plant's own parameters: ``p`` with the mismatch factors applied."""
        return p.replace(
            m_K=self.m_K * p.m_K, T_1y=self.T_1y * p.T_1y, E=self.E * p.E, T_1x=self.T_1x * p.T_1x
        )

    def describe(self) -> str:
        return (
            f"truth plant N = {self.modes}, m_K {100 * (self.m_K - 1):+.0f} %, "
            f"T_1y {100 * (self.T_1y - 1):+.0f} %, E {100 * (self.E - 1):+.0f} %, "
            f"T_1x {100 * (self.T_1x - 1):+.0f} %, noise {'on' if self.noise else 'off'}, "
            f"delay {self.delay_steps} sample(s), seed {self.seed}"
        )


@dataclass
class Run:
    """Recorded signals of one controller on the case, one entry per sample."""

    name: str
    t: FloatArray
    y_K: FloatArray
    y_Kd: FloatArray
    x_K: FloatArray
    x_Kd: FloatArray
    v_1: FloatArray
    u_y: FloatArray
    u_x: FloatArray
    cycle_ns: FloatArray
    source: str
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def e_y(self) -> FloatArray:
        return self.y_Kd - self.y_K


@dataclass
class Row:
    """One line of the table: a run and its metrics, or why it is missing."""

    name: str
    run: Run | None
    metrics: dict[str, float] | None
    note: str = ""


def first_move(traj: rf.Trajectory, dwell: float = 1.0) -> rf.Trajectory:
    """The first move of ``traj`` planned alone (same limits), ``dwell`` s before/after."""
    if not traj.moves:
        raise ValueError("the trajectory has no planned moves")
    mv = traj.moves[0]
    limits = traj.limits if traj.limits is not None else rf.Limits.paper()
    return rf.plan_moves([mv.start, mv.end], limits=limits, dwell=dwell, ts=traj.ts)


def compute_metrics(
    traj: rf.Trajectory, run: Run, lookahead: float = HORIZON * 0.003
) -> dict[str, float]:
    """The run metrics of :class:`rackfeeder.Metrics` (computed by rf-control, as for
    ``rf.simulate``) of the recorded signals, plus the cycle time p50 / p99 [s]."""
    n = len(traj)
    if len(run.t) != n:
        raise ValueError(f"run {run.name!r} has {len(run.t)} samples, the trajectory {n}")
    m, _ = _metrics(
        traj, run.t, run.y_K, run.y_Kd, run.x_K, run.x_Kd, run.v_1, run.u_y, run.u_x, lookahead
    )
    c = run.cycle_ns[run.cycle_ns > 0]
    return {
        **m,
        "cycle_p50": float(np.percentile(c, 50)) * 1e-9 if c.size else 0.0,
        "cycle_p99": float(np.percentile(c, 99)) * 1e-9 if c.size else 0.0,
    }


def run_python(
    name: str,
    make: Callable[[rf.Params, Reference, float], Controller],
    traj: rf.Trajectory,
    p: rf.Params,
    case: Case,
    ref: Reference | None = None,
) -> Run:
    """Steps :class:`rackfeeder.Plant` with a Python controller over ``traj``.

    Per sample k (as ``rf.simulate``): record the plant's true state at t_k,
    call the controller with the latest (delayed) measurement, hold its
    commands over t_s. ``make(p, ref, y_S0)`` builds the controller.
    """
    ref = ref if ref is not None else Reference.build(traj, p, HORIZON)
    y0, x0 = float(traj.y[0, 0]), float(traj.x[0, 0])
    plant = rf.Plant(
        case.plant_params(p),
        modes=case.modes,
        sensors=rf.SensorConfig(noise=case.noise, delay_steps=case.delay_steps, seed=case.seed),
        ts=traj.ts,
        y_S=y0,
        x_K=x0,
    )
    ctrl = make(p, ref, y0)
    n = len(traj)
    rec = {k: np.empty(n) for k in ("y_K", "x_K", "v_1", "u_y", "u_x", "cycle_ns")}
    meas = plant.measurement
    clock = time.perf_counter_ns
    for k in range(n):
        s = plant.state
        rec["y_K"][k] = s["y_K"]
        rec["x_K"][k] = s["x_K"]
        rec["v_1"][k] = s["v_1"]
        t0 = clock()
        v_S, v_K = ctrl.command(k, meas)
        rec["cycle_ns"][k] = clock() - t0
        if not (np.isfinite(v_S) and np.isfinite(v_K)):
            raise RuntimeError(f"{name}: non-finite command at sample {k}: ({v_S}, {v_K})")
        rec["u_y"][k] = v_S
        rec["u_x"][k] = v_K
        meas = plant.step(v_S, v_K)
    extra: dict[str, Any] = {}
    for attr in ("solve_ns", "iterations", "failures", "refactorisations", "y_ref"):
        if hasattr(ctrl, attr):
            extra[attr] = getattr(ctrl, attr)
    return Run(
        name,
        np.asarray(traj.t, dtype=float),
        rec["y_K"],
        np.asarray(traj.y[:, 0], dtype=float),
        rec["x_K"],
        np.asarray(traj.x[:, 0], dtype=float),
        rec["v_1"],
        rec["u_y"],
        rec["u_x"],
        rec["cycle_ns"],
        "python",
        extra,
    )


@dataclass(frozen=True)
class RustRun:
    """A row of the Rust controller via ``rf.simulate``: its settings, and whether
    it is designed on the plant's own parameters (what ``rf.identify`` recovers
    from a log of this plant, to < 0.1 %) instead of ``lab_rig``."""

    controller: rf.ControllerConfig
    design_on_plant: bool = False


def run_rust(
    name: str, how: RustRun, traj: rf.Trajectory, p: rf.Params, case: Case
) -> tuple[Run | None, str]:
    """The Rust MPC on the truth plant via ``rf.simulate``; ``(None, reason)`` if
    the run fails."""
    plant_cfg = rf.PlantConfig(
        kind="truth", modes=case.modes, noise=case.noise, delay_steps=case.delay_steps
    )
    design = case.plant_params(p) if how.design_on_plant else p
    ctrl_cfg = how.controller
    try:
        res = rf.simulate(
            traj,
            params=design,
            plant_params=case.plant_params(p),
            controller=ctrl_cfg,
            plant=plant_cfg,
            seed=case.seed,
        )
    except (ValueError, RuntimeError) as e:
        return None, f"skipped: rf.simulate failed: {e}"
    run = Run(
        name,
        np.asarray(res.t),
        np.asarray(res.y_K),
        np.asarray(res.y_Kd),
        np.asarray(res.x_K),
        np.asarray(res.x_Kd),
        np.asarray(res.v_1),
        np.asarray(res.u_y),
        np.asarray(res.u_x),
        np.asarray(res.cycle_time) * 1e9,
        "rust",
        {"metrics": dict(res.metrics)},
    )
    return run, ""


def _ff(p: rf.Params, ref: Reference, y0: float) -> Controller:
    from rackfeeder.baselines import FeedforwardOnly

    return FeedforwardOnly(p, ref)


def _lqr(p: rf.Params, ref: Reference, y0: float) -> Controller:
    from rackfeeder.baselines import GainScheduledLqr

    return GainScheduledLqr(p, ref, y_S0=y0)


def _qp(p: rf.Params, ref: Reference, y0: float) -> Controller:
    from rackfeeder.baselines import OsqpMpc

    return OsqpMpc(p, ref, horizon=HORIZON, u_max=2.5, y_S0=y0)


#: The controllers in table order: (name, Python factory, or a Rust run). Rows 2 to 3d
#: start from the presets (``rf.ControllerConfig.paper()`` / ``.robust()``); rows 3 and
#: 3c are the robust preset's structure re-tuned for this case (docs/comparison.md).
_PAPER = rf.ControllerConfig.paper()
_ROBUST = rf.ControllerConfig.robust()
CONTROLLERS: list[tuple[str, Callable[..., Controller] | RustRun]] = [
    ("1 feedforward only", _ff),
    (
        "2 MPC, measured + finite diff. (Rust)",
        RustRun(replace(_PAPER, observer="finite_difference")),
    ),
    (
        "3 MPC + modal Kalman + delay comp., M=36, eta=0.15, blended (Rust)",
        RustRun(replace(_ROBUST, horizon=36, eta=0.15, mu=1e-7)),
    ),
    (
        "3b same observer, the paper's M=35, eta=1 (Rust)",
        RustRun(replace(_PAPER, observer="kalman_modal", cage_inertia="energy")),
    ),
    (
        "3c controller 3 with identified parameters, M=45, eta=0.3 (Rust)",
        RustRun(replace(_ROBUST, horizon=45, eta=0.3, mu=1e-7), design_on_plant=True),
    ),
    ("3d robust tuning (bounded over the mismatch box), M=50, eta=0.5 (Rust)", RustRun(_ROBUST)),
    ("4 gain-sched. LQR + KF", _lqr),
    (
        "5 ZVD-shaped plan + drive-lag feedforward + PI, estimator of 3d (Rust)",
        RustRun(replace(_ROBUST, law="flatness", shaper="zvd")),
    ),
    ("6 QP-MPC (OSQP, hard bound 2.5 m/s)", _qp),
]


def run_comparison(
    traj: rf.Trajectory,
    p: rf.Params | None = None,
    case: Case | None = None,
    *,
    only: list[int] | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[Row]:
    """Runs the controllers (or the 1-based indices in ``only``) on ``case``."""
    p = p if p is not None else rf.Params.lab_rig()
    case = case if case is not None else Case()
    ref = Reference.build(traj, p, HORIZON)
    lookahead = HORIZON * traj.ts
    rows = []
    for i, (name, how) in enumerate(CONTROLLERS, 1):
        if only is not None and i not in only:
            continue
        if progress:
            progress(f"[{i}/{len(CONTROLLERS)}] {name}")
        row_traj = traj
        if isinstance(how, RustRun):
            run, note = run_rust(name, how, traj, p, case)
            # A shaped row follows, and is scored against, its own shaped plan.
            design = case.plant_params(p) if how.design_on_plant else p
            row_traj = rf.shaped_plan(traj, design, how.controller)
            added = [m.added_time for m in row_traj.moves if m.added_time > 0.0]
            if added:
                note = (
                    f"scored against its own shaped plan; the shaper adds "
                    f"{min(added):.3f}-{max(added):.3f} s to each move "
                    f"(plan {row_traj.duration:.2f} s instead of {traj.duration:.2f} s)"
                )
        else:
            try:
                run, note = run_python(name, how, traj, p, case, ref), ""
            except ImportError as e:
                run, note = None, f"skipped: {e}"
        metrics = compute_metrics(row_traj, run, lookahead) if run is not None else None
        if run is not None and run.extra.get("failures"):
            note = f"{run.extra['failures']} QP solves not converged (used the shifted plan)"
        if run is not None and metrics is not None and "solve_ns" in run.extra:
            sn = np.asarray(run.extra["solve_ns"], dtype=float)
            it = np.asarray(run.extra["iterations"])
            note = (note + "; " if note else "") + (
                f"OSQP solve alone p50 / p99 {np.percentile(sn, 50) / 1e3:.1f} / "
                f"{np.percentile(sn, 99) / 1e3:.1f} us, {np.percentile(it, 50):.0f} / "
                f"{it.max()} iterations (p50 / max), "
                f"{run.extra['refactorisations']} Hessian updates"
            )
        rows.append(Row(name, run, metrics, note))
    return rows


COLUMNS = [
    ("max_abs_e_y_motion", "max\\|e_y\\| motion [mm]", 1e3, 3),
    ("rms_e_y", "rms e_y motion [mm]", 1e3, 3),
    ("max_abs_e_y_rest", "max\\|e_y\\| rest [mm]", 1e3, 4),
    ("max_abs_e_y_arrived", "max\\|e_y\\| arrived [mm]", 1e3, 4),
    ("residual_v_1", "max\\|v_1\\| rest [mm]", 1e3, 4),
    ("max_abs_e_x", "max\\|e_x\\| [mm]", 1e3, 3),
    ("max_abs_u_y", "max\\|v_S\\| [m/s]", 1.0, 3),
    ("max_abs_u_x", "max\\|v_K\\| [m/s]", 1.0, 3),
    ("cycle_p50", "cycle p50 [us]", 1e6, 1),
    ("cycle_p99", "cycle p99 [us]", 1e6, 1),
]


def markdown_table(rows: list[Row]) -> str:
    """The comparison as a Markdown table, one row per controller."""
    head = "| controller | " + " | ".join(c[1] for c in COLUMNS) + " |"
    lines = [head, "|---" * (len(COLUMNS) + 1) + "|"]
    for r in rows:
        if r.metrics is None:
            cells = " | ".join("n/a" for _ in COLUMNS)
        else:
            m = r.metrics
            cells = " | ".join(f"{scale * m[key]:.{d}f}" for key, _, scale, d in COLUMNS)
        lines.append(f"| {r.name} | {cells} |")
    notes = [f"- {r.name}: {r.note}" for r in rows if r.note]
    return "\n".join(lines + ([""] + notes if notes else []))


def figures(rows: list[Row], traj: rf.Trajectory, out: Path) -> list[Path]:
    """e_y of all runs overlaid, and v_1 around the arrivals; returns the PNG paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [r.run for r in rows if r.run is not None]
    paths = []
    fig, axes = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    for run in runs:
        axes[0].plot(run.t, 1e3 * run.e_y, lw=0.8, label=run.name)
        axes[1].plot(run.t, 1e3 * run.e_y, lw=0.8, label=run.name)
    axes[0].set_ylabel("e_y = y_Kd - y_K [mm]")
    axes[0].set_title("Tracking error, truth plant (N = 3, mismatch, noise, 1-sample delay)")
    axes[1].set_ylim(-8, 8)
    axes[1].set_ylabel("e_y (zoom) [mm]")
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        for mv in traj.moves:
            ax.axvspan(mv.t_start, mv.t_end, color="0.9", zorder=0)
    axes[0].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    paths.append(out / "compare_e_y.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    moves = [m for m in traj.moves if m.duration > 0.0]
    fig, axes = plt.subplots(1, len(moves), figsize=(4 * len(moves), 3.6), squeeze=False)
    for ax, mv in zip(axes[0], moves, strict=True):
        for run in runs:
            sel = (run.t >= mv.t_end - 0.3) & (run.t <= mv.t_end + 1.0)
            ax.plot(run.t[sel] - mv.t_end, 1e3 * run.v_1[sel], lw=0.8, label=run.name)
        ax.axvline(SETTLE, color="k", lw=0.6, ls="--")
        ax.set_xlabel("t - t_arrival [s]")
        ax.set_ylim(-1.0, 1.0)
        ax.grid(True, alpha=0.3)
    axes[0][0].set_ylabel("v_1 (true q_1) [mm]")
    axes[0][0].legend(fontsize=6)
    fig.suptitle("Bending deflection at arrival (rest from the dashed line on)")
    fig.tight_layout()
    paths.append(out / "compare_v_1_arrival.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths


def cmd_compare(args: argparse.Namespace) -> int:
    """The ``rackfeeder compare`` command: table on stdout, report + figures in ``--out``."""
    if getattr(args, "peers", False):
        from rackfeeder.peers import cmd_peers

        return cmd_peers(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    p = rf.Params.from_toml(args.params) if getattr(args, "params", None) else rf.Params.lab_rig()
    case = Case(seed=getattr(args, "seed", 0))
    traj = rf.scenarios.paper(p)
    scenario = "paper scenario"
    if args.quick:
        traj = first_move(traj)
        scenario = "first move of the paper scenario (--quick)"
    print(f"rackfeeder compare: {scenario}, {traj.duration:.2f} s, {case.describe()}")
    t0 = time.perf_counter()
    rows = run_comparison(traj, p, case, progress=lambda s: print("  " + s, flush=True))
    elapsed = time.perf_counter() - t0
    table = markdown_table(rows)
    print()
    print(table)
    figs = figures(rows, traj, out)
    cmd = "rackfeeder compare" + (" --quick" if args.quick else "") + f" --out {args.out}"
    report = out / "comparison.md"
    report.write_text(
        "# rackfeeder compare\n\n"
        f"{scenario[0].upper() + scenario[1:]} ({traj.duration:.2f} s); {case.describe()}; "
        "controllers designed on `lab_rig`. Made by `" + cmd + "` "
        f"(rackfeeder {rf.__version__}, {elapsed:.1f} s). Definitions: docs/comparison.md.\n\n"
        + table
        + "\n\n"
        + "\n".join(f"![{f.stem}]({f.name})" for f in figs)
        + "\n"
    )
    print(f"\nwrote {report} and {len(figs)} figures to {out}/ ({elapsed:.1f} s)")
    return 0


def add_parser(sub: Any) -> None:
    """Adds the ``compare`` subcommand to the CLI's subparsers."""
    c = sub.add_parser("compare", help="our MPC against five baselines on the truth plant")
    c.add_argument("--out", default="rackfeeder-compare", help="output folder")
    c.add_argument("--quick", action="store_true", help="the first move only (for CI)")
    c.add_argument("--params", help="controller parameter TOML (default: lab_rig)")
    c.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    c.add_argument(
        "--peers",
        action="store_true",
        help="every horizontal law on the same loop, tuned on a training sample of the "
        "mismatch box and scored held out (DIR/results.csv, DIR/report.md)",
    )
    c.add_argument("--budget", type=int, default=8, help="--peers: candidates per law")
    c.add_argument("--train", type=int, default=4, help="--peers: training points")
    c.add_argument("--test", type=int, default=4, help="--peers: held-out interior points")
    c.add_argument(
        "--backend", default="serial", choices=["serial", "processes", "ray"], help="--peers"
    )
    c.add_argument(
        "--v-S-max",
        dest="v_S_max",
        type=float,
        default=None,
        help="--peers: lower the carriage limit [m/s] for every row (and the MPC's penalty bound)",
    )
    c.add_argument(
        "--throughput",
        type=float,
        default=None,
        metavar="MM",
        help="--peers: also the fastest replanned scenario each row tracks within MM mm "
        "of max |e_y| per move on every held-out point",
    )
    c.add_argument(
        "--weak-observer",
        action="store_true",
        help="--peers: every row on the one-mode Kalman filter (ablation, labelled as such)",
    )
    c.add_argument(
        "--write-tables",
        nargs="*",
        metavar="FILE",
        default=None,
        help="--peers: also write the tables into the markdown FILEs between their marker "
        "comments (<!-- peers-table:begin --> ... <!-- peers-table:end -->, peers-summary, "
        "peers-throughput; default README.md docs/comparison.md)",
    )
    c.add_argument(
        "--tables-tag",
        default="",
        metavar="TAG",
        help="--write-tables: fill the blocks NAME.TAG (<!-- peers-table.TAG:begin -->) instead",
    )
    c.add_argument(
        "--tables-only",
        action="store_true",
        help="--peers --write-tables: run nothing, take the tables from an existing --out DIR",
    )
    c.set_defaults(func=cmd_compare)
