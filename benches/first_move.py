"""The first move: a cautious MPC step width until the adaptation's first
accepted estimate (``adaptation.cautious_eta``), trained and held out.

    python benches/first_move.py [--machine lab_rig|industrial_mast] [--workers 1]
        [--etas 0.1 0.15 0.2 0.25 0.3] [--mus 1e-8 1e-5 1e-4 1e-3] [--modes 3]

The machine's tuned configuration (docs/robustness/MACHINE.toml, m_K adaptation
on) with ``cautious_eta`` None (off) and each of ``--etas``. Training: the box's
corners shrunk to 80 % and 4 random points (rng seed 0), noise seed 0, as in
``rf.tune``; the candidate with the smallest worst training score (then the
smallest median) is chosen. Held out: the 16 corners, the centre and 8 face
centres, 8 random points (rng seed 1), noise seeds 1 and 2. The machine's two
scenarios, truth plant N = ``--modes``, rig noise, one-sample delay; the
controller is given the nominal parameters and is not told the payload.
``--mus``: the first move with another regularisation mu (training points
only; the first move of a run with that mu throughout, which is what a mu
schedule until the first accepted estimate would run). Prints a markdown section.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from collections.abc import Sequence
from pathlib import Path

import rackfeeder as rf
from rackfeeder.runconfig import load_run
from rackfeeder.tuning import Bounds, Run, evaluate, held_out_points, machine_scenarios
from rackfeeder.tuning.study import ISSUE_BOX, RIG_PLANT, points

TUNED = Path(__file__).resolve().parent.parent / "docs" / "robustness"
LIMITS = {"lab_rig": rf.Limits.paper, "industrial_mast": rf.Limits.industrial}


def _cautious(c: rf.ControllerConfig, eta: float | None) -> rf.ControllerConfig:
    return dataclasses.replace(c, adaptation=dataclasses.replace(c.adaptation, cautious_eta=eta))


def _name(eta: float | None) -> str:
    return "off" if eta is None else f"{eta:g}"


def _where(r: Run) -> str:
    f = ", ".join(f"{k} x {v:.3g}" for k, v in r.factors.items())
    return f"{f} ({r.scenario}, seed {r.seed})"


def _key(r: Run) -> tuple[str, str, int]:
    return (_where(r), r.scenario, r.seed)


def _row(name: str, runs: Sequence[Run], first_bound: float) -> str:
    v = [r.verdict for r in runs]
    first_ok = sum(x.first_move <= first_bound for x in v)
    worst = max(runs, key=lambda r: r.verdict.score)
    return (
        f"| {name} | {sum(x.passes for x in v)} / {len(v)} | {first_ok} / {len(v)} "
        f"| {sum(x.bounded for x in v)} / {len(v)} "
        f"| {1e3 * statistics.median(x.first_move for x in v):.2f} / "
        f"{1e3 * max(x.first_move for x in v):.2f} "
        f"| {1e3 * statistics.median(x.later_moves for x in v):.2f} / "
        f"{1e3 * max(x.later_moves for x in v):.2f} | {1e3 * max(x.rest for x in v):.3f} "
        f"| {1e3 * max(x.e_x for x in v):.2f} | {worst.verdict.score:.2f} at {_where(worst)} |"
    )


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--machine", choices=sorted(LIMITS), default="lab_rig")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--etas", type=float, nargs="+", default=[0.1, 0.15, 0.2, 0.25, 0.3])
    ap.add_argument("--mus", type=float, nargs="*", default=[1e-8, 1e-5, 1e-4, 1e-3])
    ap.add_argument("--modes", type=int, default=3)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    run = load_run(TUNED / f"{args.machine}.toml")
    nominal: rf.Params = run["params"]
    tuned: rf.ControllerConfig = run["controller"]
    limits = LIMITS[args.machine]()
    scen = machine_scenarios(nominal, limits)
    bounds = Bounds.for_machine(nominal, limits)
    plant = dataclasses.replace(RIG_PLANT, modes=args.modes)
    train = points(ISSUE_BOX, "train", samples=4, seed=0)
    held = held_out_points(ISSUE_BOX)

    def runs(eta: float | None, pts: Sequence[dict[str, float]], seeds: list[int]) -> list[Run]:
        c = _cautious(tuned, eta)
        return evaluate(nominal, c, pts, scen, seeds, bounds, plant=plant, workers=args.workers)

    cands: list[float | None] = [None, *args.etas]
    training = {eta: runs(eta, train, [0]) for eta in cands}
    t_train = time.perf_counter() - t0

    def rank(eta: float | None) -> tuple[float, float]:
        s = [r.verdict.score for r in training[eta]]
        return (max(s), statistics.median(s))

    chosen = min(cands, key=rank)
    train_rows = [
        f"| {_name(eta)} | {rank(eta)[0]:.2f} | {rank(eta)[1]:.2f} | "
        f"{1e3 * max(r.verdict.first_move for r in training[eta]):.2f} |"
        for eta in cands
    ]
    held_runs = {eta: runs(eta, held, [1, 2]) for eta in dict.fromkeys([None, chosen])}
    base = held_runs[None]
    worst_first = sorted(base, key=lambda r: -r.verdict.first_move)[:6]
    by_key = {eta: {_key(r): r for r in rr} for eta, rr in held_runs.items()}
    corner_rows = [
        f"| {_where(r)} | "
        + " | ".join(f"{1e3 * by_key[eta][_key(r)].verdict.first_move:.2f}" for eta in held_runs)
        + " |"
        for r in worst_first
    ]
    mu_rows = []
    for mu in [m for m in args.mus if m != tuned.mu]:
        rr = evaluate(
            nominal,
            dataclasses.replace(tuned, mu=mu),
            train,
            scen,
            [0],
            bounds,
            plant=plant,
            workers=args.workers,
        )
        f = [r.verdict.first_move for r in rr]
        mu_rows.append(f"| {mu:.3g} | {1e3 * statistics.median(f):.2f} / {1e3 * max(f):.2f} |")
    f0 = [r.verdict.first_move for r in training[None]]
    mu_rows.insert(
        0, f"| {tuned.mu:.3g} (tuned) | {1e3 * statistics.median(f0):.2f} / {1e3 * max(f0):.2f} |"
    )
    b = bounds
    lines = [
        f"Machine `{args.machine}` (docs/robustness/{args.machine}.toml: M = {tuned.horizon}, "
        f"eta = {tuned.eta:.3g}, mu = {tuned.mu:.3g}, m_K adaptation on), truth plant "
        f"N = {args.modes}; bounds first / later / rest / e_x {1e3 * b.first_move:.2f} / "
        f"{1e3 * b.later_moves:.2f} / {1e3 * b.rest:.3f} / {1e3 * b.e_x:.2f} mm.",
        "",
        f"Training ({len(train)} points x {len(scen)} scenarios x noise seed 0 = "
        f"{len(train) * len(scen)} runs per candidate; {t_train:.0f} s):",
        "",
        "| cautious_eta | worst score | median score | max first-move max\\|e_y\\| [mm] |",
        "|---|---|---|---|",
        *train_rows,
        "",
        f"Chosen on the training runs: cautious_eta = {_name(chosen)}. Held out "
        f"({len(held)} points x {len(scen)} scenarios x noise seeds 1, 2 = "
        f"{len(held) * len(scen) * 2} runs):",
        "",
        "| cautious_eta | meets every bound | first move within bound | bounded "
        "| first move median / max [mm] | later moves median / max [mm] | rest max [mm] "
        "| e_x max [mm] | worst score |",
        "|---|---|---|---|---|---|---|---|---|",
        *[_row(_name(eta), rr, b.first_move) for eta, rr in held_runs.items()],
        "",
        "First-move max |e_y| [mm] at the six held-out runs where it is largest without "
        "the cautious step width:",
        "",
        "| run | " + " | ".join(f"cautious_eta {_name(eta)}" for eta in held_runs) + " |",
        "|---" * (len(held_runs) + 1) + "|",
        *corner_rows,
        "",
        "The first move with another mu (training runs, eta as tuned):",
        "",
        "| mu | first move median / max [mm] |",
        "|---|---|",
        *mu_rows,
        "",
        f"Wall clock {time.perf_counter() - t0:.0f} s (--workers {args.workers}).",
    ]
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
