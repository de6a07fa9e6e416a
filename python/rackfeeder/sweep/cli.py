"""``rackfeeder sweep SWEEP.toml --out DIR``: run a sweep file, write table, summary, figures."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from rackfeeder.sweep import report, runfile
from rackfeeder.sweep.runner import BACKENDS, run
from rackfeeder.sweep.table import write_parquet


def cmd_sweep(args: argparse.Namespace) -> int:
    spec = runfile.load(args.file)
    backend = args.backend or spec.backend
    workers = args.workers if args.workers is not None else spec.workers
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"rackfeeder sweep: {len(spec.cases)} cases from {spec.path}, backend {backend}")
    t0 = time.perf_counter()
    table = run(
        spec.cases,
        backend=backend,  # type: ignore[arg-type]
        workers=workers,
        progress=not args.no_progress,
        address=spec.address,
    )
    elapsed = time.perf_counter() - t0
    info = {
        "sweep_file": str(spec.path),
        "sweep_file_text": spec.text,
        "bounds": spec.bounds,
        "swept": spec.swept,
    }
    parquet = write_parquet(table, out / "sweep.parquet", info)
    text = report.summary(
        table,
        bounds=spec.bounds,
        metric=spec.metric,
        swept=spec.swept,
        title=f"sweep {spec.path.name}",
    )
    text += (
        f"\nRan in {elapsed:.1f} s ({len(spec.cases) / elapsed:.1f} runs/s, backend {backend}).\n"
    )
    figs = [
        report.heatmap(table, spec.heatmap, spec.metric, out / "heatmap.png"),
        report.histogram(table, spec.metric, out / "histogram.png", spec.bounds.get(spec.metric)),
    ]
    text += "\n" + "\n".join(f"![{f.stem}]({f.name})" for f in figs) + "\n"
    (out / "summary.md").write_text(text)
    print(text)
    print(f"wrote {parquet}, {out / 'summary.md'} and {len(figs)} figures")
    return 0


def add_parser(sub: Any) -> None:
    s = sub.add_parser("sweep", help="run many closed-loop cases from a sweep file (docs/sweep.md)")
    s.add_argument("file", help="sweep file: a run file plus a [sweep] section")
    s.add_argument("--out", required=True, help="output folder (table, summary, figures)")
    s.add_argument("--backend", choices=BACKENDS, help="overrides [sweep] backend")
    s.add_argument("--workers", type=int, help="overrides [sweep] workers")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.set_defaults(func=cmd_sweep)
