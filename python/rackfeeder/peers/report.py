"""A ``compare --peers`` folder: ``results.csv``, ``report.json`` and
``report.md`` written (:func:`write_report`) and read back (:func:`load`),
with the summary and throughput tables and the box plot."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeAlias

import numpy as np

from rackfeeder import sweep
from rackfeeder.peers.run import SPEEDS, TIMED, Throughput, Tuned
from rackfeeder.peers.space import BOX, SPACES


def throughput_table(results: Sequence[Throughput], base_time: float) -> str:
    """Markdown: the fastest admissible plan per row against the unshaped plan's
    move time ``base_time`` [s] at speed 1."""
    lines = [
        "| controller | fastest speed factor | total move time [s] | vs the plan at speed 1 |",
        "|---|---|---|---|",
    ]
    for r in results:
        if r.speed is None or r.move_time is None:
            lines.append(f"| {r.law} | none within {1e3 * r.threshold:.1f} mm | — | — |")
            continue
        failed = (
            " (fails at " + ", ".join(f"{s:.2f}" for s in r.failed_below) + ")"
            if r.failed_below
            else ""
        )
        lines.append(
            f"| {r.law} | {r.speed:.2f}{failed} | {r.move_time:.3f} | "
            f"{100 * (r.move_time / base_time - 1):+.0f} % |"
        )
    return "\n".join(lines) + "\n"


def write_csv(rows: Sequence[Mapping[str, Any]], path: Path) -> Path:
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    return path


#: Summary columns: (column of :func:`held_out_rows`, heading, scale).
SUMMARY = [
    ("duration", "move time [s]", 1.0),
    ("added_time", "added by shaper [s]", 1.0),
    ("time_to_settled", "start to settled [s]", 1.0),
    ("max_abs_e_y", "max\\|e_y\\| [mm]", 1e3),
    ("rms_e_y", "rms e_y [mm]", 1e3),
    ("max_abs_e_y_rest", "max\\|e_y\\| rest [mm]", 1e3),
    ("residual_v_1", "max\\|v_1\\| rest [mm]", 1e3),
    ("settling_time", "settling [s]", 1.0),
    ("max_abs_u_y", "max\\|v_S\\| [m/s]", 1.0),
    ("saturated", "limited cycles per run", 1.0),
]


def _fmt(v: float) -> str:
    """A figure, or "never" for the settling time of a move that never settles."""
    return f"{v:.3f}" if math.isfinite(v) else "never"


def summary_table(
    tuned: Sequence[Scored],
    rows: Sequence[Mapping[str, Any]],
    times: Mapping[str, Mapping[str, Mapping[str, float]]] | None = None,
) -> str:
    """Median / worst over the held-out moves per controller (markdown); with
    ``times`` (:func:`timings`) the compute per cycle, p50 / p99 / worst."""
    head = "| controller | candidates | train score [mm] | " + " | ".join(
        f"{h} median / worst" for _, h, _ in SUMMARY
    )
    if times is not None:
        head += " | " + " | ".join(f"{h} p50 / p99 / worst" for _, h in TIMED)
    n_cols = 3 + len(SUMMARY) + (len(TIMED) if times is not None else 0)
    lines = [head + " |", "|" + "---|" * n_cols]
    for t in tuned:
        mine = [r for r in rows if r["controller"] == t.law]
        failed = sum(1 for r in mine if r.get("error"))
        cells = [t.law, str(t.candidates), f"{1e3 * t.train_score:.3f}"]
        for key, _, scale in SUMMARY:
            v = np.array([r[key] for r in mine if not r.get("error")], dtype=float)
            if v.size == 0:
                cells.append("—")
                continue
            med, worst = np.nanmedian(v) * scale, np.max(v) * scale
            cells.append(f"{_fmt(med)} / {_fmt(worst)}")
        if times is not None:
            for part, _ in TIMED:
                c = times[t.law][part]
                cells.append(" / ".join(f"{1e6 * c[q]:.2f}" for q in ("p50", "p99", "max")))
        if failed:
            cells[0] += f" ({failed} runs failed)"
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def figure(tuned: Sequence[Scored], rows: Sequence[Mapping[str, Any]], path: Path) -> Path | None:
    """Box plots of the held-out per-move max |e_y| and RMS e_y per controller
    (``None`` without matplotlib)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, (key, label) in zip(
        axes,
        [("max_abs_e_y", "max |e_y| per move [mm]"), ("rms_e_y", "RMS e_y per move [mm]")],
        strict=True,
    ):
        data = [
            [1e3 * r[key] for r in rows if r["controller"] == t.law and not r.get("error")]
            for t in tuned
        ]
        ax.boxplot(data, tick_labels=[t.law for t in tuned])
        ax.set_ylabel(label)
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
        ax.tick_params(axis="x", labelrotation=20)
    fig.suptitle("held-out points of the mismatch box, per move")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


@dataclass(frozen=True)
class LawRecord:
    """A row's tuning as ``report.json`` stores it: the law, how many candidates
    it had (its tuning budget), its training score [m] and its chosen knobs
    (``"section.field"`` or ``"field"`` of :data:`SPACES`: value)."""

    law: str
    candidates: int
    train_score: float
    settings: dict[str, float]

    @classmethod
    def of(cls, t: Tuned) -> LawRecord:
        def value(sec: str, name: str) -> float:
            return float(getattr(getattr(t.controller, sec) if sec else t.controller, name))

        settings = {
            f"{sec}.{name}" if sec else name: value(sec, name)
            for sec, name, *_ in SPACES.get(t.law, [])
        }
        return cls(t.law, t.candidates, t.train_score, settings)


#: A row's tuning as the tables read it (its law, candidates and training
#: score): fresh from :func:`~rackfeeder.peers.run.tune` or read back by :func:`load`.
Scored: TypeAlias = Tuned | LawRecord


@dataclass(frozen=True)
class Report:
    """A ``compare --peers`` folder read back by :func:`load`: the command, each
    row's tuning, the held-out rows of ``results.csv`` (numbers parsed), the
    training points (``case``, ``seed``, ``factors``), the timings
    (:func:`timings`), the throughput (:func:`throughput` and the plan's move
    time at speed 1 [s]) with the speeds tried, and the run's wall time [s]."""

    cmd: str
    laws: list[LawRecord]
    rows: list[dict[str, Any]]
    train: list[dict[str, Any]]
    note: str = ""
    times: dict[str, dict[str, dict[str, float]]] | None = None
    speed: tuple[list[Throughput], float] | None = None
    speeds: tuple[float, ...] = SPEEDS
    seconds: float | None = None


def _cell(text: str) -> Any:
    """A results.csv cell: int, float, str, or None for an empty cell."""
    if text == "":
        return None
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def load(out: Path) -> Report:
    """Reads ``out/results.csv`` and ``out/report.json`` (written by :func:`write_report`)."""
    out = Path(out)
    path = out / "report.json"
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: {e.msg} at line {e.lineno} column {e.colno}") from None
    with (out / "results.csv").open(newline="") as f:
        rows = [{k: _cell(v) for k, v in r.items()} for r in csv.DictReader(f)]
    try:
        speed = None
        if data["throughput"] is not None:
            found = [
                Throughput(**{**r, "failed_below": tuple(r["failed_below"])})
                for r in data["throughput"]["rows"]
            ]
            speed = (found, float(data["throughput"]["base_time"]))
        return Report(
            cmd=data["cmd"],
            laws=[LawRecord(**r) for r in data["laws"]],
            rows=rows,
            train=data["train"],
            note=data["note"],
            times=data["times"],
            speed=speed,
            speeds=tuple(data["throughput"]["speeds"]) if speed else SPEEDS,
            seconds=data["seconds"],
        )
    except (KeyError, TypeError) as e:
        raise ValueError(f"{path}: missing or malformed entry {e}") from None


def write_report(
    out: Path,
    tuned: Sequence[Tuned],
    rows: Sequence[Mapping[str, Any]],
    cmd: str,
    note: str = "",
    times: Mapping[str, Mapping[str, Mapping[str, float]]] | None = None,
    speed: tuple[Sequence[Throughput], float] | None = None,
    train: Sequence[sweep.Case] = (),
    seconds: float | None = None,
    speeds: Sequence[float] = SPEEDS,
) -> Path:
    """``out/results.csv``, ``out/report.json`` and ``out/report.md`` (made from
    the first two as read back by :func:`load`); returns the report's path.
    ``times``: :func:`timings`; ``speed``: :func:`throughput` and the plan's
    move time at speed 1 [s], ``speeds`` the factors it tried; ``train``: the
    training points; ``seconds``: the run's wall time."""
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / "results.csv")
    data = {
        "cmd": cmd,
        "note": note,
        "seconds": seconds,
        "box": BOX,
        "laws": [dataclasses.asdict(LawRecord.of(t)) for t in tuned],
        "train": [{"case": c.case_id, "seed": c.seed, "factors": dict(c.factors)} for c in train],
        "times": times,
        "throughput": None
        if speed is None
        else {
            "base_time": speed[1],
            "speeds": list(speeds),
            "rows": [dataclasses.asdict(r) for r in speed[0]],
        },
    }
    (out / "report.json").write_text(json.dumps(data, indent=1) + "\n")
    report = load(out)
    fig = figure(report.laws, report.rows, out / "peers_e_y.png")
    path = out / "report.md"
    path.write_text(report_markdown(report, fig))
    return path


def report_markdown(report: Report, fig: Path | None = None) -> str:
    """The text of ``report.md``: the summary table, timings, throughput, settings."""
    settings = "\n".join(
        f"- `{r.law}`: " + ", ".join(f"{k} = {v:.4g}" for k, v in r.settings.items())
        for r in report.laws
        if r.settings
    )
    speed = report.speed
    return (
        "# rackfeeder compare --peers\n\n"
        f"`{report.cmd}`\n\n"
        "Every row: the robust preset's estimator, design model, reference and vertical "
        "channel in the Rust loop; only the horizontal law differs (and for `zvd` the "
        "plan: ZVD-shaped, scored against itself). Tuned by the same "
        "random search with the same budget on a training sample of the box "
        f"{BOX} (noise seed 0), scored on held-out points (corners + fresh interior "
        "points, noise seeds 1 and 2), per move.\n\n"
        + (f"**{report.note}**\n\n" if report.note else "")
        + summary_table(report.laws, report.rows, report.times)
        + (
            "\nCompute per cycle timed in Rust on one held-out case, the rows one after "
            "another in one process (estimator = observer update and input record; "
            "law + vertical = the horizontal law and eq. (16)).\n"
            if report.times is not None
            else ""
        )
        + (
            "\nThroughput: the plan's waypoints replanned at speed s (v, a, j scaled by "
            f"s, s^2, s^3; s in {min(report.speeds)} ... {max(report.speeds)}), the fastest "
            "s at which every held-out point "
            f"keeps max |e_y| in motion <= {1e3 * speed[0][0].threshold:.1f} mm against the "
            "row's own plan:\n\n" + throughput_table(*speed)
            if speed is not None and speed[0]
            else ""
        )
        + "\nChosen settings:\n\n"
        + settings
        + "\n\nPer-move figures: results.csv.\n"
        + (f"\n![{fig.stem}]({fig.name})\n" if fig is not None else "")
    )
