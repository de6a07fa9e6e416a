"""Adaptation during a move and of the beam's stiffness, chosen on a training
sample and reported on held-out points: the tuned configuration of each machine
(docs/robustness/MACHINE.toml) with variants of ``[controller.adaptation]``.

    python benches/adaptation_choice.py [--workers 2] [--machines lab_rig industrial_mast]

Candidates: the per-move estimate (m_K applied 0.5 s after each arrival),
and the estimate applied also up to 3 times during the move (``in_motion``)
with: m_K alone, or E estimated jointly (``stiffness``, samples above
kappa 0.8 left out, E's prior at the nominal E weighted x1 / x10 / x30 of
m_K's: ``stiffness_prior_factor``); the m_K prior at x1 / x1.2 / x1.35 / x1.5
the nominal m_K (``prior_factor``: the model the first move starts on); the
default excitation threshold or a lower one (``min_excitation`` 0.1
m^2/s^3: the industrial scenario's slow y moves stay below the default 0.5).
Each machine gets the candidate of the smallest worst score over its
scenario and Fig. 8 training runs together; candidates within 1 % of it
count as equal and are ranked by their worst scenario score, then the
median (Fig. 8 is set mostly by M, eta, mu and the observer noise, which
``benches/robustness.py`` searches next; the adaptation's prior sets the
model it is damped with).
With ``--write`` the chosen settings replace
``[controller.adaptation]`` of each machine's run file (``benches/robustness.py``
then tunes with them). Training: the box's corners shrunk to
80 % towards the centre and 4 random points (rng seed 0), noise seed 0, truth
plants N = 3 and N = 6, both scenarios of each machine. Held
out: the 16 corners, the centre and 8 face centres, 8 random points (rng seed
1), noise seeds 1 and 2, N = 3 and N = 6, without and with the payload
announced. The controller is given the nominal parameters;
rig noise, one-sample delay. Prints a markdown section.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import statistics
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import rackfeeder as rf
from rackfeeder.runconfig import load_run
from rackfeeder.tuning import (
    Bounds,
    Run,
    evaluate,
    machine_scenarios,
    machine_trajectory,
    run_toml,
)
from rackfeeder.tuning.cli import MACHINES
from rackfeeder.tuning.study import (
    ISSUE_BOX,
    RIG_PLANT,
    DisturbanceRun,
    fig8,
    held_out_points,
    payload_told,
    points,
)

TUNED = Path(__file__).resolve().parent.parent / "docs" / "robustness"
PLANTS = {n: dataclasses.replace(RIG_PLANT, modes=n) for n in (3, 6)}

#: name -> changes to the tuned file's AdaptationSettings.
_DEFAULT = rf.AdaptationSettings()
PER_MOVE = {
    "in_motion": 0,
    "stiffness": False,
    "max_kappa": 1.0,
    "min_excitation": _DEFAULT.min_excitation,
    "prior_factor": 1.0,
    "stiffness_prior_factor": 1.0,
}


def _candidate(e_prior: float | None, prior: float, min_excitation: float) -> tuple[str, dict]:
    name = "in motion x3"
    changes: dict[str, object] = {**PER_MOVE, "in_motion": 3, "min_excitation": min_excitation}
    if e_prior is not None:
        name += f" + E (max_kappa 0.8, E prior x{e_prior:g})"
        changes.update(stiffness=True, max_kappa=0.8, stiffness_prior_factor=e_prior)
    if prior != 1.0:
        name += f", m_K prior x{prior:g}"
        changes["prior_factor"] = prior
    if min_excitation != _DEFAULT.min_excitation:
        name += f", min_excitation {min_excitation:g}"
    return name, changes


CANDIDATES: dict[str, dict[str, object]] = {
    "per move": PER_MOVE,
    **dict(
        _candidate(e, prior, x)
        for prior in (1.0, 1.2, 1.35, 1.5)
        for e in (None, 1.0, 10.0, 30.0)
        for x in (_DEFAULT.min_excitation, 0.1)
    ),
}


#: Overall worst scores within this share of the best count as equal.
TIE = 0.01


def _choose(scores: dict[str, tuple[float, float, float]]) -> str:
    """The candidate of the smallest worst score over the scenario and the
    Fig. 8 runs together; those within :data:`TIE` of it count as equal and
    are ranked by their worst scenario score, then its median."""
    best = min(v[0] for v in scores.values())
    tied = [n for n, v in scores.items() if v[0] <= (1.0 + TIE) * best]
    return min(tied, key=lambda n: scores[n][1:])


def _variant(cfg: rf.ControllerConfig, changes: dict[str, object]) -> rf.ControllerConfig:
    return dataclasses.replace(cfg, adaptation=dataclasses.replace(cfg.adaptation, **changes))


@functools.cache
def _machine(machine: str) -> tuple[rf.Params, rf.Limits, Bounds]:
    """The run file's nominal parameters, the machine's limits and bounds
    (read once: ``--write`` changes only the controller section)."""
    nominal: rf.Params = load_run(TUNED / f"{machine}.toml")["params"]
    limits = MACHINES[machine][1]()
    return nominal, limits, Bounds.for_machine(nominal, limits)


def _runs(
    machine: str,
    cfg: rf.ControllerConfig,
    pts: Sequence[dict[str, float]],
    seeds: Sequence[int],
    workers: int,
    announced: bool = False,
) -> list[Run]:
    nominal, limits, bounds = _machine(machine)
    design: Callable[[rf.Params], rf.Params] | None = None
    if announced:
        cfg, design, bounds = payload_told(nominal, cfg, bounds)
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


def _fig8(
    machine: str,
    cfg: rf.ControllerConfig,
    pts: Sequence[dict[str, float]],
    seeds: Sequence[int],
    workers: int,
) -> list[DisturbanceRun]:
    nominal, _, bounds = _machine(machine)
    out: list[DisturbanceRun] = []
    for plant in PLANTS.values():
        out += fig8(nominal, cfg, pts, list(seeds), bounds, plant=plant, workers=workers)
    return out


def _row(name: str, runs: Sequence[Run], fig: Sequence[DisturbanceRun] = ()) -> str:
    v = [r.verdict for r in runs]
    worst = max(runs, key=lambda r: r.verdict.score)
    return (
        f"| {name} | {sum(x.passes for x in v)} / {len(v)} | {sum(x.bounded for x in v)} / "
        f"{len(v)} | {1e3 * statistics.median(x.first_move for x in v):.2f} / "
        f"{1e3 * max(x.first_move for x in v):.2f} | "
        f"{1e3 * statistics.median(x.later_moves for x in v):.2f} / "
        f"{1e3 * max(x.later_moves for x in v):.2f} | {1e3 * max(x.rest for x in v):.3f} | "
        f"{1e3 * max(x.e_x for x in v):.2f} | {worst.verdict.score:.2f} at "
        f"{worst.where()}, N = {worst.plant.modes} | "
        + (f"{sum(d.score <= 1.0 for d in fig)} / {len(fig)}" if fig else "")
        + " |"
    )


HEADER = [
    "| configuration | meets every bound | bounded | max\\|e_y\\| first move median / max "
    "[mm] | later moves median / max [mm] | rest max [mm] | max\\|e_x\\| [mm] | worst score "
    "| Fig. 8 in time |",
    "|---|---|---|---|---|---|---|---|---|",
]


def _setup(
    doc: str, argv: Sequence[str] | None
) -> tuple[argparse.Namespace, list[dict[str, float]], list[dict[str, float]], dict]:
    """The command line (``--workers``, ``--machines``, ``--write``), the
    training and held-out points, and each machine's run-file controller."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--machines", nargs="+", default=list(MACHINES), choices=list(MACHINES))
    ap.add_argument("--write", action="store_true", help="write the choice into the run files")
    args = ap.parse_args(argv)
    train = points(ISSUE_BOX, "train", samples=4, seed=0)
    held = held_out_points(ISSUE_BOX, samples=8, seed=1)
    tuned = {m: load_run(TUNED / f"{m}.toml")["controller"] for m in args.machines}
    return args, train, held, tuned


def main(argv: Sequence[str] | None = None) -> int:
    t0 = time.perf_counter()
    args, train, held, tuned = _setup(__doc__, argv)
    lines = ["### Training (chosen on these)", ""]
    lines += [
        "| candidate | "
        + " | ".join(f"{m} worst / median score, Fig. 8 worst" for m in args.machines)
        + " |",
        "|---|" + "---|" * len(args.machines),
    ]
    scores: dict[str, dict[str, tuple[float, float, float]]] = {m: {} for m in args.machines}
    for name, changes in CANDIDATES.items():
        cells = []
        for m in args.machines:
            cfg = _variant(tuned[m], changes)
            s = [r.verdict.score for r in _runs(m, cfg, train, [0], args.workers)]
            f8 = max(d.score for d in _fig8(m, cfg, train, [0], args.workers))
            cells.append(f"{max(s):.2f} / {statistics.median(s):.2f} / {f8:.2f}")
            scores[m][name] = (max(max(s), f8), max(s), statistics.median(s))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    chosen = {m: _choose(scores[m]) for m in args.machines}
    lines += [""] + [f"Chosen for {m}: **{c}** ({CANDIDATES[c]})." for m, c in chosen.items()]
    lines.append("")
    for m in args.machines:
        lines += [f"### Held out: {m}", "", *HEADER]
        for name in dict.fromkeys(["per move", chosen[m]]):
            cfg = _variant(tuned[m], CANDIDATES[name])
            lines.append(
                _row(
                    name,
                    _runs(m, cfg, held, [1, 2], args.workers),
                    _fig8(m, cfg, held, [1, 2], args.workers),
                )
            )
            lines.append(
                _row(
                    f"{name}, payload announced (bounds x 0.375 / 0.75)",
                    _runs(m, cfg, held, [1, 2], args.workers, announced=True),
                )
            )
        lines.append("")
    lines.append(_footer(held, train, time.perf_counter() - t0, args.workers))
    print("\n".join(lines))
    if args.write:
        for m, c in chosen.items():
            _write(m, lambda cfg, c=c: _variant(cfg, CANDIDATES[c]))
    return 0


def _footer(held: Sequence[object], train: Sequence[object], seconds: float, workers: int) -> str:
    """The run counts and the wall clock under the tables."""
    return (
        f"{len(held)} held-out points x 2 scenarios x seeds [1, 2] x N = 3, 6 = "
        f"{len(held) * 8} runs per row; training {len(train)} points x 2 scenarios x seed 0 x "
        f"N = 3, 6 = {len(train) * 4} runs per candidate and machine. "
        f"Wall clock {seconds:.0f} s (--workers {workers})."
    )


def _write(machine: str, change: Callable[[rf.ControllerConfig], rf.ControllerConfig]) -> None:
    """Rewrites the machine's run file with ``change`` applied to its controller."""
    path = TUNED / f"{machine}.toml"
    run = load_run(path)
    cfg = change(run["controller"])
    path.write_text(run_toml(run["params"], cfg, machine_trajectory(MACHINES[machine][1]())))


if __name__ == "__main__":
    raise SystemExit(main())
