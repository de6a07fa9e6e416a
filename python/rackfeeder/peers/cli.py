"""``rackfeeder compare --peers`` (its options are defined with ``compare``'s)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import rackfeeder as rf
from rackfeeder.peers.report import load, summary_table, throughput_table, write_report
from rackfeeder.peers.run import run_peers, samples, throughput, timings
from rackfeeder.peers.space import LAWS, WEAK_OBSERVER
from rackfeeder.peers.tables import TABLE_FILES, write_tables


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
