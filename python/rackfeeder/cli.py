"""The ``rackfeeder`` command line."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence

import rackfeeder as rf


def _cmd_model(args: argparse.Namespace) -> int:
    p = rf.Params.from_toml(args.params) if args.params else rf.Params.lab_rig()
    kappas = [float(k) for k in args.kappa.split(",")]
    print(
        "rackfeeder design model"
        + (f" ({args.params})" if args.params else " (lab_rig, representative)")
        + f", cage inertia {args.cage_inertia}"
    )
    header = (
        f"{'kappa':>6} {'f_1 [Hz]':>9} {'zeta [%]':>9} {'k_V0':>6} {'k_V1':>7} "
        f"{'k_V2 [s]':>9} {'k_V3 [s^2]':>11} {'k_V4 [s^3]':>11}"
    )
    print(header)
    print("-" * len(header))
    for kappa in kappas:
        f, zeta = rf.model.first_mode(p, kappa, cage_inertia=args.cage_inertia)
        k = rf.model.feedforward_gains(p, kappa, cage_inertia=args.cage_inertia)
        print(
            f"{kappa:6.2f} {f:9.3f} {100 * zeta:9.3f} {k[0]:6.1f} {k[1]:7.4f} "
            f"{k[2]:9.5f} {k[3]:11.3e} {k[4]:11.3e}"
        )
    return 0


METRIC_COLUMNS = [
    ("max_abs_e_y_motion", "max|e_y| motion"),
    ("max_abs_e_y_rest", "max|e_y| rest"),
    ("max_abs_e_y_arrived", "max|e_y| arrived"),
    ("max_abs_e_x", "max|e_x|"),
    ("rms_e_y", "rms e_y"),
    ("residual_v_1", "max|v_1| rest"),
]


def metrics_table(runs: dict[str, rf.SimResult]) -> str:
    """A Markdown table of the metrics in mm, one row per run."""
    head = "| controller | " + " | ".join(f"{c} [mm]" for _, c in METRIC_COLUMNS)
    head += " | max|u_y| [m/s] | cycle p50 / p99 [us] |"
    lines = [head, "|" + "---|" * (len(METRIC_COLUMNS) + 3)]
    for name, r in runs.items():
        m = r.metrics
        ct = r.cycle_time_percentiles()
        cells = " | ".join(f"{1e3 * m[k]:.4f}" for k, _ in METRIC_COLUMNS)
        lines.append(
            f"| {name} | {cells} | {m['max_abs_u_y']:.3f} | "
            f"{1e6 * ct['p50']:.2f} / {1e6 * ct['p99']:.2f} |"
        )
    return "\n".join(lines)


def _settling_time(r: rf.SimResult, t_from: float, level: float) -> float | None:
    """Time after ``t_from`` from which |v_1| stays below ``level``."""
    import numpy as np

    idx = np.nonzero((r.t >= t_from) & (np.abs(r.v_1) >= level))[0]
    if idx.size == 0:
        return 0.0
    last = idx[-1]
    if last + 1 >= r.t.size:
        return None
    return float(r.t[last + 1] - t_from)


def _cmd_demo(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    from rackfeeder import plots

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    p = rf.Params.from_toml(args.params) if args.params else rf.Params.lab_rig()
    traj = rf.scenarios.paper(p)
    print(f"rackfeeder demo: paper scenario ({traj.duration:.2f} s, {len(traj)} samples of 3 ms)")
    paper = rf.ControllerConfig.paper()
    configs = {
        "MPC M=35 frozen (paper)": paper,
        "MPC M=35 planned": dataclasses.replace(paper, scheduling="planned"),
        "MPC M=35 blended ref.": dataclasses.replace(paper, reference="blended"),
        "feedforward only": dataclasses.replace(paper, law="feedforward_only"),
    }
    runs = {}
    t0 = time.perf_counter()
    for i, (name, cfg) in enumerate(configs.items(), 1):
        print(f"  [{i}/{len(configs) + 2}] {name} ...", flush=True)
        runs[name] = rf.simulate(traj, params=p, controller=cfg)
    # Fig. 8: the beam deflected by 10 mm at rest at kappa = 0.5.
    t_on, v0 = 1.0, 0.010
    rest = rf.plan_moves([(0.5, 0.5 * p.l)], dwell=22.0)
    print(f"  [{len(configs) + 1}/{len(configs) + 2}] disturbance, control on at {t_on} s ...")
    on = rf.simulate(
        rest, params=p, plant=rf.PlantConfig(disturbance_v_1=v0, disturbance_t_on=t_on)
    )
    print(f"  [{len(configs) + 2}/{len(configs) + 2}] disturbance, control off ...")
    off = rf.simulate(
        rest, params=p, plant=rf.PlantConfig(disturbance_v_1=v0, disturbance_t_on=float("inf"))
    )
    elapsed = time.perf_counter() - t0
    table = metrics_table(runs)
    settle_on = _settling_time(on, t_on, 0.05 * v0)
    settle_off = _settling_time(off, 0.0, 0.05 * v0)
    dist = (
        f"Disturbance (Fig. 8): v_1(0) = {1e3 * v0:g} mm at kappa = 0.5. With control on at "
        f"{t_on:g} s, |v_1| < 5 % after {settle_on:.3f} s "
        f"(max |v_S| {on.metrics['max_abs_u_y']:.3f} m/s); without control: "
        + (f"after {settle_off:.1f} s" if settle_off is not None else "not within 22 s")
        + "."
    )
    print()
    print(table)
    print()
    print(dist)
    figs = [
        plots.fig4_trajectories(runs["MPC M=35 frozen (paper)"], out / "fig4_trajectories.png"),
        plots.fig5_6_errors(runs, out / "fig5_6_errors.png"),
        plots.fig7_bending(runs["MPC M=35 frozen (paper)"], out / "fig7_bending.png"),
        plots.fig8_disturbance(on, off, t_on, out / "fig8_disturbance.png"),
    ]
    report = out / "report.md"
    report.write_text(
        "# rackfeeder demo\n\n"
        "Paper scenario (Fig. 4) on the design-model plant, `lab_rig` (representative "
        "parameters), exact model, no noise, no delay. Metrics are defined in "
        "`rackfeeder.simulation`.\n\n"
        + table
        + "\n\n"
        + dist
        + "\n\n"
        + "\n".join(f"![{f.stem}]({f.name})" for f in figs)
        + f"\n\nSimulated in {elapsed:.2f} s.\n"
    )
    print(f"\nwrote {report} and {len(figs)} figures to {out}/ (simulations took {elapsed:.2f} s)")
    return 0


def _cmd_experiment(args: argparse.Namespace) -> int:
    p = rf.Params.from_toml(args.params) if args.params else rf.Params.lab_rig()
    x_K0 = 0.5 * p.l if args.x_K0 is None else args.x_K0
    design = rf.experiments.standard_design(p, hold=args.hold)
    n = rf.experiments.write_commands(design, args.out, x_K0)
    print(
        f"wrote {n} commands ({n * design.ts:.1f} s) to {args.out}; play them with rackfeederd:\n"
        f'  [trajectory]\n  source = "commands"\n  csv = "{args.out}"\n'
        f"  start = [0.0, {x_K0}]\n"
        "then: rackfeeder identify TELEMETRY.csv --out params.toml"
    )
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from rackfeeder.runconfig import run_from_toml

    res = run_from_toml(args.config)
    print(metrics_table({args.config: res}))
    return 0


def _cmd_order(args: argparse.Namespace) -> int:
    import json

    with rf.daemon.Client(args.socket) as c:
        r = c.move(args.to[0], args.to[1], payload_kg=args.payload, wait=args.wait,
                   timeout=args.timeout)  # fmt: skip
    print(json.dumps(r))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rackfeeder",
        description="Model predictive trajectory control for high-speed rack feeders.",
    )
    parser.add_argument("--version", action="version", version=rf.__version__)
    sub = parser.add_subparsers(dest="command", required=True)
    m = sub.add_parser("model", help="bending mode and feedforward gains at several cage heights")
    m.add_argument("--params", help="parameter TOML file (default: the embedded lab_rig)")
    m.add_argument("--kappa", default="0,0.25,0.5,0.75,1", help="comma-separated kappa values")
    m.add_argument(
        "--cage-inertia",
        choices=["paper", "energy"],
        default="paper",
        help="cage term of m22: eq. (5) as printed (default) or from the kinetic energy",
    )
    m.set_defaults(func=_cmd_model)
    d = sub.add_parser("demo", help="the paper scenario in closed loop: metrics, figures, report")
    d.add_argument(
        "--out", default="rackfeeder-demo", help="output folder (default ./rackfeeder-demo)"
    )
    d.add_argument("--params", help="parameter TOML file (default: the embedded lab_rig)")
    d.set_defaults(func=_cmd_demo)
    s = sub.add_parser(
        "simulate", help="run a daemon config file's run with rf.simulate (docs/settings.md)"
    )
    s.add_argument("--config", required=True, help="a rackfeederd config file (docs/daemon.md)")
    s.set_defaults(func=_cmd_simulate)
    e = sub.add_parser(
        "experiment",
        help="write the standard identification experiment as commands for rackfeederd",
    )
    e.add_argument("--out", required=True, help="commands CSV (t, v_S, v_K, segment)")
    e.add_argument("--params", help="nominal parameter TOML (default: the embedded lab_rig)")
    e.add_argument(
        "--x-K0", dest="x_K0", type=float, help="cage height at the start [m] (default l/2)"
    )
    e.add_argument("--hold", type=float, default=6.0, help="free-decay hold per height [s]")
    e.set_defaults(func=_cmd_experiment)
    rf.identify.add_cli_parser(sub)  # rackfeeder identify LOG --out params.toml
    from rackfeeder.compare import add_parser as add_compare_parser

    add_compare_parser(sub)  # rackfeeder compare [--out DIR] [--quick]
    from rackfeeder.telemetry import add_cli_parser as add_plot_log_parser

    add_plot_log_parser(sub)  # rackfeeder plot-log LOG [--out DIR]
    from rackfeeder.sweep.cli import add_parser as add_sweep_parser

    add_sweep_parser(sub)  # rackfeeder sweep SWEEP.toml --out DIR
    o = sub.add_parser("order", help="send a transport order to a running rackfeederd")
    o.add_argument("--socket", required=True, help="the daemon's control socket")
    o.add_argument("--to", nargs=2, type=float, required=True, metavar=("Y", "X"),
                   help="target y_K x_K [m]")  # fmt: skip
    o.add_argument("--payload", type=float, help="payload [kg] (default 0)")
    o.add_argument("--wait", action="store_true", help="wait until done; print its figures")
    o.add_argument("--timeout", type=float, help="with --wait: give up after this many s")
    o.set_defaults(func=_cmd_order)
    from rackfeeder.tuning.cli import add_parser as add_tune_parser

    add_tune_parser(sub)  # rackfeeder tune [--machine M] [--box ...] --out tuned.toml
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (ValueError, RuntimeError, OSError) as e:
        print(f"rackfeeder: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
