"""Drive-lag estimation over the issue's box, held out: the tuned configuration
of a machine (docs/robustness/MACHINE.toml, m_K adaptation on) with and
without the online estimate of T_1y and T_1x.

    python benches/drive_lag.py [--machine lab_rig|industrial_mast] [--workers 1]
        [--random 8] [--seeds 1 2]

Box m_K x [0.75, 2], E x [0.9, 1.1], T_1y x [0.8, 1.2], T_1x x [0.9, 1.1];
points: the 16 corners, the centre and 8 face centres, ``--random`` interior
points (rng seed 1); the machine's two scenarios (``machine_scenarios``: the
paper or industrial one and ``mixed``); truth plant N = 3, rig
noise, one-sample delay; noise seeds ``--seeds``. The drive-lag settings are
the defaults (not tuned on the box). Prints a markdown section.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import rackfeeder as rf
from rackfeeder.runconfig import load_run
from rackfeeder.sweep.cases import scaled_params
from rackfeeder.tuning import Bounds, Run, evaluate, machine_scenarios
from rackfeeder.tuning.cli import MACHINES
from rackfeeder.tuning.study import ISSUE_BOX, RIG_PLANT, points

TUNED = Path(__file__).resolve().parent.parent / "docs" / "robustness"


def _row(name: str, runs: Sequence[Run], direct: tuple[float, float, float]) -> str:
    v = [r.verdict for r in runs]
    first = max(x.first_move for x in v)
    later = max(x.later_moves for x in v)
    rest = max(x.rest for x in v)
    e_x = max(x.e_x for x in v)
    worst = max(runs, key=lambda r: r.verdict.score)
    return (
        f"| {name} | {sum(x.passes for x in v)} / {len(v)} | {sum(x.bounded for x in v)} / "
        f"{len(v)} | {1e3 * statistics.median(x.first_move for x in v):.2f} / "
        f"{1e3 * first:.2f} | {1e3 * statistics.median(x.later_moves for x in v):.2f} / "
        f"{1e3 * later:.2f} | {1e3 * rest:.3f} | {1e3 * e_x:.2f} / {1e3 * direct[0]:.2f} | "
        f"{100 * direct[1]:.2f} / {100 * direct[2]:.2f} | {worst.verdict.score:.2f} at "
        f"{worst.where()} |"
    )


def _direct(
    nominal: rf.Params,
    controller: rf.ControllerConfig,
    design: Callable[[rf.Params], rf.Params] | None,
    pts: Sequence[dict[str, float]],
    trajectories: dict[str, rf.Trajectory],
    seed: int,
) -> tuple[float, float, float]:
    """Over the points x scenarios at noise seed ``seed``: the largest max |e_x|
    of the later moves [m] and the largest relative error of the model's T_1y,
    T_1x at the end of a run."""
    e_x, err_y, err_x = 0.0, 0.0, 0.0
    for pt in pts:
        pp = scaled_params(nominal, "point", pt)
        for traj in trajectories.values():
            r = rf.simulate(
                traj,
                params=design(pp) if design is not None else nominal,
                plant_params=pp,
                controller=controller,
                plant=RIG_PLANT,
                seed=seed,
            )
            assert r.T_1y_model is not None and r.T_1x_model is not None
            e_x = max([e_x, *(m.max_abs_e_x for m in r.moves[1:])])
            err_y = max(err_y, abs(float(r.T_1y_model[-1]) / pp.T_1y - 1.0))
            err_x = max(err_x, abs(float(r.T_1x_model[-1]) / pp.T_1x - 1.0))
    return e_x, err_y, err_x


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--machine", choices=sorted(MACHINES), default="lab_rig")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--random", type=int, default=8)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    run = load_run(TUNED / f"{args.machine}.toml")
    nominal: rf.Params = run["params"]
    tuned: rf.ControllerConfig = run["controller"]
    with_lags = dataclasses.replace(tuned, drive_lag=rf.DriveLagSettings(enabled=True))
    cage_only = dataclasses.replace(
        tuned, drive_lag=rf.DriveLagSettings(enabled=True, carriage=False)
    )
    limits = MACHINES[args.machine][1]()
    trajectories = machine_scenarios(nominal, limits)
    pts = (
        points(ISSUE_BOX, "corners")
        + points(ISSUE_BOX, "midpoints")
        + points(ISSUE_BOX, "random", samples=args.random, seed=1)
    )
    bounds = Bounds.for_machine(nominal, limits)

    def told(pp: rf.Params) -> rf.Params:
        return nominal.replace(T_1y=pp.T_1y, T_1x=pp.T_1x)

    rows = []
    for name, cfg, design in [
        ("m_K adaptation", tuned, None),
        ("m_K adaptation + drive-lag estimate", with_lags, None),
        ("m_K adaptation + drive-lag estimate, T_1x only (carriage = false)", cage_only, None),
        ("m_K adaptation, plant's lags told from the start", tuned, told),
    ]:
        runs = evaluate(
            nominal,
            cfg,
            pts,
            trajectories,
            args.seeds,
            bounds,
            workers=args.workers,
            design=design,
        )
        direct = _direct(nominal, cfg, design, pts, trajectories, args.seeds[0])
        rows.append(_row(name, runs, direct))
    n_runs = len(pts) * len(trajectories) * len(args.seeds)
    lines = [
        "| configuration | meets every bound | bounded | max\\|e_y\\| first move "
        "median / max [mm] | max\\|e_y\\| later moves median / max [mm] | rest max [mm] "
        "| max\\|e_x\\| all / later moves [mm] | model's T_1y / T_1x error at the end [%] "
        "| worst score |",
        "|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        f"{len(pts)} points x {len(trajectories)} scenarios x seeds {args.seeds} = {n_runs} "
        "runs per configuration (the later-move e_x and the lag errors: the largest over "
        f"the {len(pts) * len(trajectories)} runs of seed {args.seeds[0]}). "
        f"Wall clock {time.perf_counter() - t0:.0f} s (--workers {args.workers}).",
    ]
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
