"""The weight of an announced payload's m_K prior
(``[controller.adaptation] announced_weight_factor``), chosen on the announced
training runs and reported on held-out points, for each machine's run file
(docs/robustness/MACHINE.toml).

    python benches/announced_weight.py [--workers 2] [--machines lab_rig industrial_mast] [--write]

With the payload announced (``tuning.payload_told``: the controller told the
plant's m_K, ``payload_known``), the adaptation still learns E, and m_K and E
trade off in the one-mode row: a light m_K prior lets the in-move estimates
swing m_K far from the told value. The factor multiplies only the m_K prior's
weight while the m_K is told; runs without an announced payload are bit for
bit those of factor 1, so nothing else in docs/robustness.md changes.

Candidates: 1, 3, 10, 30, 100, 1000. Each machine gets the smallest worst
score over its announced training runs; candidates within 1 % of it count as
equal and the smallest factor among them is kept (the least change from the
unannounced prior). Training and held-out sets as in
``benches/adaptation_choice.py``: training the box's corners shrunk to 80 %
and 4 random points, noise seed 0; held out the 16 corners, the centre, 8 face
centres and 8 random points, noise seeds 1 and 2; truth plants N = 3 and 6, both
scenarios of each machine. With ``--write`` the choice goes into the run files.
Prints a markdown section.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Sequence
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from adaptation_choice import HEADER, TIE, _footer, _row, _runs, _setup, _write  # noqa: E402

import rackfeeder as rf  # noqa: E402

CANDIDATES = (1.0, 3.0, 10.0, 30.0, 100.0, 1000.0)


def _with(cfg: rf.ControllerConfig, factor: float) -> rf.ControllerConfig:
    ad = dataclasses.replace(cfg.adaptation, announced_weight_factor=factor)
    return dataclasses.replace(cfg, adaptation=ad)


def _choose(worst: dict[float, float]) -> float:
    """The smallest factor within :data:`TIE` of the smallest worst score."""
    best = min(worst.values())
    return min(f for f, w in worst.items() if w <= (1.0 + TIE) * best)


def main(argv: Sequence[str] | None = None) -> int:
    t0 = time.perf_counter()
    args, train, held, tuned = _setup(__doc__, argv)
    lines = [
        "### Training, payload announced (chosen on these)",
        "",
        "| announced_weight_factor | "
        + " | ".join(f"{m}: worst score, within bounds" for m in args.machines)
        + " |",
        "|---|" + "---|" * len(args.machines),
    ]
    worst: dict[str, dict[float, float]] = {m: {} for m in args.machines}
    for f in CANDIDATES:
        cells = []
        for m in args.machines:
            runs = _runs(m, _with(tuned[m], f), train, [0], args.workers, announced=True)
            worst[m][f] = max(r.verdict.score for r in runs)
            ok = sum(r.verdict.passes for r in runs)
            cells.append(f"{worst[m][f]:.3f}, {ok} / {len(runs)}")
        lines.append(f"| {f:g} | " + " | ".join(cells) + " |")
    chosen = {m: _choose(worst[m]) for m in args.machines}
    lines += [""] + [f"Chosen for {m}: **{c:g}**." for m, c in chosen.items()] + [""]
    for m in args.machines:
        lines += [f"### Held out, payload announced: {m}", "", *HEADER]
        for f in dict.fromkeys([1.0, chosen[m]]):
            runs = _runs(m, _with(tuned[m], f), held, [1, 2], args.workers, announced=True)
            lines.append(_row(f"announced_weight_factor {f:g} (bounds x 0.375 / 0.75)", runs))
        lines.append("")
    lines.append(_footer(held, train, time.perf_counter() - t0, args.workers))
    print("\n".join(lines))
    if args.write:
        for m, c in chosen.items():
            _write(m, lambda cfg, c=c: _with(cfg, c))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
