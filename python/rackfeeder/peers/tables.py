"""The tables of a :class:`Report` for README.md and docs/comparison.md, and
:func:`write_tables`, which puts them between their marker comments."""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rackfeeder.peers.report import Report, summary_table, throughput_table
from rackfeeder.peers.run import TIMED, Throughput

#: The compact table's columns: (results.csv column, heading, scale, bold the best?).
COMPACT = [
    ("max_abs_e_y", "max\\|e_y\\| [mm]", 1e3, True),
    ("rms_e_y", "rms e_y [mm]", 1e3, True),
    ("max_abs_e_y_rest", "max\\|e_y\\| rest [mm]", 1e3, True),
    ("residual_v_1", "max\\|v_1\\| rest [mm]", 1e3, True),
    ("time_to_settled", "start to settled [s]", 1.0, True),
    ("max_abs_u_y", "peak \\|v_S\\| [m/s]", 1.0, False),
]


def _short(v: float) -> str:
    """Three significant digits (three decimals below 1), "never" for inf."""
    if not math.isfinite(v):
        return "never"
    digits = 3 if abs(v) < 1 else 2 if abs(v) < 10 else 1 if abs(v) < 100 else 0
    return f"{v:.{digits}f}"


def _median_worst(rows: Sequence[Mapping[str, Any]], key: str) -> tuple[float, float] | None:
    v = np.array([r[key] for r in rows if not r.get("error")], dtype=float)
    return None if v.size == 0 else (float(np.nanmedian(v)), float(np.max(v)))


def _bold_best(cells: list[list[str]], values: list[float | None]) -> None:
    """Bolds ``cells[i][0]`` where ``values[i]`` is the smallest (ties too), unless all equal."""
    shown = [c[0] for c in cells]
    finite = [v for v in values if v is not None]
    if not finite or len(set(shown)) == 1:
        return
    best = min(finite)
    for c, v in zip(cells, values, strict=True):
        if v is not None and _short(v) == _short(best):
            c[0] = f"**{c[0]}**"


def _budget(report: Report) -> str:
    """The tuning budget in words: 24 candidates per law (`feedforward_only`: 1, no knob)."""
    counts = [r.candidates for r in report.laws]
    common = max(set(counts), key=counts.count)
    rest = [
        f"`{r.law}`: {r.candidates}" + (", no knob" if not r.settings else "")
        for r in report.laws
        if r.candidates != common
    ]
    return f"{common} candidates per law" + (f" ({'; '.join(rest)})" if rest else "")


def _command(report: Report) -> str:
    """The report's command with its output folder shown as DIR."""
    return re.sub(r"--out \S+", "--out DIR", report.cmd)


def _runs(report: Report) -> int:
    """Held-out runs per law (case x seed)."""
    first = report.laws[0].law
    return len({(r["case"], r["seed"]) for r in report.rows if r["controller"] == first})


def _speed_cell(t: Throughput, base_time: float, speeds: Sequence[float]) -> str:
    if t.speed is None or t.move_time is None:
        return f"none of {min(speeds):.2f}×–{max(speeds):.2f}×"
    failed = (
        "; fails at " + ", ".join(f"{s:.2f}×" for s in t.failed_below) if t.failed_below else ""
    )
    return f"{t.speed:.2f}× ({100 * (t.move_time / base_time - 1):+.0f} %{failed})"


def compact_table(report: Report) -> str:
    """The README's table: per law its tuning budget and the held-out median /
    worst of the :data:`COMPACT` figures per move, the move time (with a
    shaper's added time), the compute per cycle and the fastest plan, with a
    caption naming the command; the best median and worst per column in bold."""
    mm = None if report.speed is None else 1e3 * report.speed[0][0].threshold
    limited = any((r.get("saturated") or 0) > 0 for r in report.rows)
    head = ["law", "candidates", "move time [s] (added by shaper)"]
    head += [h for _, h, _, _ in COMPACT]
    head += ["limited cycles per run"] if limited else []
    head += ["estimator / law [µs] p50 (p99)"] if report.times is not None else []
    head += [f"fastest plan within {mm:.1f} mm"] if mm is not None else []
    body: list[list[str]] = []
    mine = {r.law: [row for row in report.rows if row["controller"] == r.law] for r in report.laws}
    for r in report.laws:
        cells = [f"`{r.law}`", str(r.candidates)]
        d, a = _median_worst(mine[r.law], "duration"), _median_worst(mine[r.law], "added_time")
        if d is None or a is None:
            cells.append("—")
        else:
            cells.append(
                f"{d[0]:.3f} / {d[1]:.3f}" + (f" (+{a[0]:.3f} / +{a[1]:.3f})" if a[1] > 0 else "")
            )
        body.append(cells)
    for key, _, scale, best in COMPACT + ([("saturated", "", 1.0, False)] if limited else []):
        stats = [_median_worst(mine[r.law], key) for r in report.laws]
        for q in (0, 1):
            qs = [None if s is None else scale * s[q] for s in stats]
            parts = [["—" if v is None else _short(v)] for v in qs]
            if best:
                _bold_best(parts, qs)
            for cells, part in zip(body, parts, strict=True):
                cells.append(part[0] if q == 0 else f"{cells.pop()} / {part[0]}")
    if report.times is not None:
        for cells, r in zip(body, report.laws, strict=True):
            t = report.times[r.law]
            cells.append(
                " / ".join(
                    f"{1e6 * t[part]['p50']:.2f} ({1e6 * t[part]['p99']:.2f})" for part, _ in TIMED
                )
            )
    if report.speed is not None:
        found = {t.law: t for t in report.speed[0]}
        for cells, r in zip(body, report.laws, strict=True):
            cells.append(_speed_cell(found[r.law], report.speed[1], report.speeds))
    for cells, r in zip(body, report.laws, strict=True):
        failed = sum(1 for row in mine[r.law] if row.get("error"))
        if failed:
            cells[0] += f" ({failed} runs failed)"
    took = f", {report.seconds:.0f} s" if report.seconds is not None else ""
    caption = (
        f"`{_command(report)}`{took}: median / worst per move over {_runs(report)} held-out runs "
        f"per law, tuned on {len(report.train)} training point"
        + ("" if len(report.train) == 1 else "s")
        + f" with {_budget(report)}"
        + (
            "; compute per cycle timed in Rust for every row on one held-out case"
            if report.times is not None
            else ""
        )
        + (f"; {report.note}" if report.note else "")
        + ".\n\n"
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(c) + " |" for c in body]
    return caption + "\n".join(lines) + "\n"


def full_table(report: Report) -> str:
    """docs/comparison.md's table: report.md's summary table with its command."""
    took = f" ({report.seconds:.0f} s)" if report.seconds is not None else ""
    return (
        f"`{_command(report)}`{took}, held-out moves, median / worst"
        + (
            " (compute per cycle timed in Rust for every row, p50 / p99 / worst, µs)"
            if report.times is not None
            else ""
        )
        + ":\n\n"
        + summary_table(report.laws, report.rows, report.times)
    )


def throughput_block(report: Report) -> str:
    """The throughput table with its threshold (or a line saying the run had none)."""
    if report.speed is None or not report.speed[0]:
        return f"`{_command(report)}` measured no throughput (add `--throughput MM`).\n"
    mm = 1e3 * report.speed[0][0].threshold
    speeds = ", ".join(f"{s:g}" for s in report.speeds)
    caption = f"`{_command(report)}`, s ∈ {{{speeds}}}, threshold {mm:.1f} mm:\n\n"
    return caption + throughput_table(*report.speed)


#: The blocks :func:`write_tables` fills, by marker name
#: (``<!-- NAME:begin -->`` ... ``<!-- NAME:end -->``).
BLOCKS: dict[str, Callable[[Report], str]] = {
    "peers-table": compact_table,
    "peers-summary": full_table,
    "peers-throughput": throughput_block,
}

#: The files ``--write-tables`` fills when it names none.
TABLE_FILES = ("README.md", "docs/comparison.md")


def _block(text: str, _match: re.Match[str]) -> str:
    return text


def write_tables(
    report: Report, files: Sequence[Path | str] = TABLE_FILES, tag: str = ""
) -> list[Path]:
    """Replaces every :data:`BLOCKS` block in ``files`` with ``report``'s table
    (with ``tag`` the blocks ``NAME.TAG``, e.g. ``<!-- peers-table.bounds:begin -->``,
    so one file can hold the tables of several runs); a file without any such
    block, or with a begin marker and no end marker after it, is an error
    naming the file (and the marker's line)."""
    if tag and not re.fullmatch(r"[A-Za-z0-9_-]+", tag):
        raise ValueError(f"table tag {tag!r}: letters, digits, '-' and '_' only")
    done = []
    for name in files:
        path = Path(name)
        text = path.read_text()
        count = 0
        for block, make in BLOCKS.items():
            block = f"{block}.{tag}" if tag else block
            begin, end = f"<!-- {block}:begin -->", f"<!-- {block}:end -->"
            pattern = re.compile(re.escape(begin) + r"\n.*?" + re.escape(end), re.S)
            at = text.find(begin)
            if at >= 0 and not pattern.search(text, at):
                line = text.count("\n", 0, at) + 1
                raise ValueError(f"{path}:{line}: {begin} has no {end} after it")
            table = make(report)
            # A function as the replacement: the table's backslashes stay literal.
            text, n = pattern.subn(functools.partial(_block, f"{begin}\n{table}{end}"), text)
            count += n
        if count == 0:
            first = f"peers-table.{tag}" if tag else "peers-table"
            raise ValueError(f"{path}: no table block (<!-- {first}:begin --> ... :end -->)")
        path.write_text(text)
        done.append(path)
    return done
