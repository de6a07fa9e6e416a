"""Adaptation during a move and of the beam's stiffness, chosen on a training
sample and reported on held-out points: the tuned configuration of each machine
(docs/robustness/MACHINE.toml) with variants of ``[controller.adaptation]``.

    python benches/adaptation_choice.py [--workers 2] [--machines lab_rig industrial_mast]

Candidates: the per-move estimate (m_K applied 0.5 s after each arrival);
applied also 1 or 3 times during the move (``in_motion``); with E estimated
jointly (``stiffness``); with the samples above a cage height ratio left out
(``max_kappa`` 0.9 / 0.8); with a lower excitation threshold
(``min_excitation`` 0.1 / 0.02 m^2/s^3: the industrial scenario's slow y moves
stay below the default 0.5). With ``--write`` the chosen settings replace
``[controller.adaptation]`` of each machine's run file (``benches/robustness.py``
then tunes with them). Training: the box's corners shrunk to
80 % towards the centre and 4 random points (rng seed 0), noise seed 0, truth
plants N = 3 and N = 6, both scenarios of each machine. Each machine gets the
candidate of the smallest worst training score on its own training sample
(ties: the smaller median), as `rackfeeder tune` chooses per machine. Held
out: the 16 corners, the centre and 8 face centres, 8 random points (rng seed
1), noise seeds 1 and 2, N = 3 and N = 6, without and with the payload
announced. The controller is given the nominal parameters;
rig noise, one-sample delay. Prints a markdown section.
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
from rackfeeder.tuning import Bounds, Run, evaluate, machine_scenarios, run_toml
from rackfeeder.tuning.study import ISSUE_BOX, RIG_PLANT, held_out_points, points

TUNED = Path(__file__).resolve().parent.parent / "docs" / "robustness"
LIMITS = {"lab_rig": rf.Limits.paper, "industrial_mast": rf.Limits.industrial}
PLANTS = {n: dataclasses.replace(RIG_PLANT, modes=n) for n in (3, 6)}

#: name -> changes to the tuned file's AdaptationSettings.
PER_MOVE = {
    "in_motion": 0,
    "stiffness": False,
    "max_kappa": 1.0,
    "min_excitation": rf.AdaptationSettings().min_excitation,
}
CANDIDATES: dict[str, dict[str, object]] = {
    "per move": PER_MOVE,
    **{f"in motion x{n}": {**PER_MOVE, "in_motion": n} for n in (1, 3)},
    **{
        f"in motion x3 + E, max_kappa {k}": {
            **PER_MOVE,
            "in_motion": 3,
            "stiffness": True,
            "max_kappa": k,
        }
        for k in (1.0, 0.9, 0.8)
    },
    **{
        f"in motion x3{e}, min_excitation {x}": {
            **PER_MOVE,
            "in_motion": 3,
            "stiffness": bool(e),
            "max_kappa": 0.8 if e else 1.0,
            "min_excitation": x,
        }
        for e in ("", " + E, max_kappa 0.8")
        for x in (0.1, 0.02)
    },
}


def _variant(cfg: rf.ControllerConfig, changes: dict[str, object]) -> rf.ControllerConfig:
    return dataclasses.replace(cfg, adaptation=dataclasses.replace(cfg.adaptation, **changes))


def _runs(
    machine: str,
    cfg: rf.ControllerConfig,
    pts: Sequence[dict[str, float]],
    seeds: Sequence[int],
    workers: int,
    announced: bool = False,
) -> list[Run]:
    run = load_run(TUNED / f"{machine}.toml")
    nominal: rf.Params = run["params"]
    limits = LIMITS[machine]()
    bounds = Bounds.for_machine(nominal, limits)
    design: Callable[[rf.Params], rf.Params] | None = (
        (lambda pp: nominal.replace(m_K=pp.m_K)) if announced else None
    )
    if announced:
        bounds = dataclasses.replace(
            bounds,
            first_move=0.375 * bounds.first_move,
            later_moves=0.75 * bounds.later_moves,
        )
    out: list[Run] = []
    for plant in PLANTS.values():
        out += evaluate(
            nominal,
            cfg,
            pts,
            machine_scenarios(nominal, limits),
            list(seeds),
            bounds,
            plant=plant,
            workers=workers,
            design=design,
        )
    return out


def _row(name: str, runs: Sequence[Run]) -> str:
    v = [r.verdict for r in runs]
    worst = max(runs, key=lambda r: r.verdict.score)
    return (
        f"| {name} | {sum(x.passes for x in v)} / {len(v)} | {sum(x.bounded for x in v)} / "
        f"{len(v)} | {1e3 * statistics.median(x.first_move for x in v):.2f} / "
        f"{1e3 * max(x.first_move for x in v):.2f} | "
        f"{1e3 * statistics.median(x.later_moves for x in v):.2f} / "
        f"{1e3 * max(x.later_moves for x in v):.2f} | {1e3 * max(x.rest for x in v):.3f} | "
        f"{1e3 * max(x.e_x for x in v):.2f} | {worst.verdict.score:.2f} at "
        f"{worst.where()}, N = {worst.plant.modes} |"
    )


HEADER = [
    "| configuration | meets every bound | bounded | max\\|e_y\\| first move median / max "
    "[mm] | later moves median / max [mm] | rest max [mm] | max\\|e_x\\| [mm] | worst score |",
    "|---|---|---|---|---|---|---|---|",
]


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--machines", nargs="+", default=list(LIMITS), choices=list(LIMITS))
    ap.add_argument("--write", action="store_true", help="write the choice into the run files")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    train = points(ISSUE_BOX, "train", samples=4, seed=0)
    held = held_out_points(ISSUE_BOX, samples=8, seed=1)
    tuned = {m: load_run(TUNED / f"{m}.toml")["controller"] for m in args.machines}
    lines = ["### Training (chosen on these)", ""]
    lines += [
        "| candidate | " + " | ".join(f"{m} worst / median score" for m in args.machines) + " |",
        "|---|" + "---|" * len(args.machines),
    ]
    scores: dict[str, dict[str, tuple[float, float]]] = {m: {} for m in args.machines}
    for name, changes in CANDIDATES.items():
        cells = []
        for m in args.machines:
            runs = _runs(m, _variant(tuned[m], changes), train, [0], args.workers)
            s = [r.verdict.score for r in runs]
            cells.append(f"{max(s):.2f} / {statistics.median(s):.2f}")
            scores[m][name] = (max(s), statistics.median(s))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    chosen = {m: min(scores[m], key=lambda n, m=m: scores[m][n]) for m in args.machines}
    lines += [""] + [f"Chosen for {m}: **{c}** ({CANDIDATES[c]})." for m, c in chosen.items()]
    lines.append("")
    for m in args.machines:
        lines += [f"### Held out: {m}", "", *HEADER]
        for name in dict.fromkeys(["per move", chosen[m]]):
            cfg = _variant(tuned[m], CANDIDATES[name])
            lines.append(_row(name, _runs(m, cfg, held, [1, 2], args.workers)))
            lines.append(
                _row(
                    f"{name}, payload announced (bounds x 0.375 / 0.75)",
                    _runs(m, cfg, held, [1, 2], args.workers, announced=True),
                )
            )
        lines.append("")
    lines.append(
        f"{len(held)} held-out points x 2 scenarios x seeds [1, 2] x N = 3, 6 = "
        f"{len(held) * 8} runs per row; training {len(train)} points x 2 scenarios x seed 0 x "
        f"N = 3, 6 = {len(train) * 4} runs per candidate and machine. "
        f"Wall clock {time.perf_counter() - t0:.0f} s (--workers {args.workers})."
    )
    print("\n".join(lines))
    if args.write:
        for m, c in chosen.items():
            path = TUNED / f"{m}.toml"
            run = load_run(path)
            path.write_text(run_toml(run["params"], _variant(run["controller"], CANDIDATES[c])))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
