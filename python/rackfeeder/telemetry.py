"""rackfeederd telemetry: read the daemon's CSV into numpy arrays and plot it.

>>> import rackfeeder as rf
>>> tel = rf.read_telemetry("rackfeederd-telemetry.csv")  # doctest: +SKIP
>>> tel["e_y"].max()  # doctest: +SKIP

The columns are documented in docs/daemon.md (section "Telemetry"):
:data:`COLUMNS` in file order. Integer columns (:data:`INT_COLUMNS`) come back
as ``int64``, the others as ``float64`` (NaN where the daemon wrote NaN, e.g.
the estimate columns when the controller did not run). Two derived columns
are added: ``e_y = y_K - y_Kd`` and ``e_x = x_K - x_Kd``. Files written
before the estimate or the model columns (:data:`MODEL_COLUMNS`) existed are
read with those columns NaN (``adapt`` 0).

:func:`rackfeeder.read_log` reads the same file for identification (the
columns ``t, v_S, v_K, y_S, x_K`` and ``v_1`` as ``v_1_gauge``).

``rackfeeder plot-log LOG [--out DIR]`` (:func:`plot_telemetry`) draws desired
vs actual positions, the tracking errors, the deflection with its estimate,
the commands, wake-up lateness and compute time to PNG files.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from rackfeeder._csvio import read_table

__all__ = [
    "COLUMNS",
    "ESTIMATE_COLUMNS",
    "FLAGS",
    "INT_COLUMNS",
    "MODEL_COLUMNS",
    "TelemetryError",
    "add_cli_parser",
    "plot_telemetry",
    "read_telemetry",
]

#: The estimated-state columns (``ControlLoop::last_estimate()``).
ESTIMATE_COLUMNS = ("y_S_hat", "v_1_hat", "y_S_dot_hat", "v_1_dot_hat")

#: The controller's design model per cycle: its m_K, the adaptation's last
#: raw m_K, its E, what became of the estimate, its drive lags.
MODEL_COLUMNS = ("m_K_model", "m_K_raw", "E_model", "adapt", "T_1y_model", "T_1x_model")

#: Every column of the daemon's telemetry CSV, in file order (docs/daemon.md;
#: the same as ``rackfeederd::telemetry::COLUMNS``, tested against the daemon).
COLUMNS = (
    "cycle", "t", "k", "state", "y_Kd", "x_Kd", "y_K", "x_K", "y_S", "v_1",
    "v_S", "v_K", "u_d", "lateness_ns", "compute_ns", "missed", "flags", "bad_run",
    "mono_ns",
) + ESTIMATE_COLUMNS + MODEL_COLUMNS  # fmt: skip

#: Columns holding integers (returned as int64).
INT_COLUMNS = frozenset(
    (
        "cycle", "k", "state", "lateness_ns", "compute_ns", "missed", "flags", "bad_run",
        "mono_ns", "adapt",
    )
)  # fmt: skip

#: Columns a file may lack (written before they existed).
_OPTIONAL = ESTIMATE_COLUMNS + MODEL_COLUMNS

#: The ``state`` column's values.
STATES = {0: "idle", 1: "running", 2: "stopping", 3: "faulted", 4: "done"}

#: The fault bits of the ``flags`` column.
FLAGS = {
    "missing": 1, "late": 2, "bad_crc": 4, "bad_format": 8, "out_of_sequence": 16,
    "non_finite": 32, "implausible": 64, "controller_error": 128, "deadline_miss": 256,
    "saturated": 512, "backend_error": 1024, "limited": 2048, "burst": 4096,
    "foreign": 8192, "params_swapped": 16384, "sequence_reset": 32768,
}  # fmt: skip

Array = npt.NDArray[Any]


class TelemetryError(ValueError):
    """The telemetry file is unusable (missing columns, malformed rows)."""


def read_telemetry(path: str | os.PathLike[str]) -> dict[str, Array]:
    """Read a rackfeederd telemetry CSV into a dict of numpy arrays.

    Every documented column (:data:`COLUMNS`) is returned, plus ``e_y`` and
    ``e_x``. Lines starting with ``#`` are ignored, other unknown columns
    are kept (as float64). Files written before the estimate or the model
    columns existed are accepted: those columns are then all NaN (``adapt``
    0, none). A missing
    documented column or a malformed value raises :class:`TelemetryError`
    naming it."""
    path = Path(path)
    header, rows = read_table(path, TelemetryError)
    missing = [c for c in COLUMNS if c not in header and c not in _OPTIONAL]
    if missing:
        raise TelemetryError(
            f"{path}: missing column(s) {', '.join(missing)} (have: {', '.join(header)})"
        )
    cells: list[list[str]] = [[] for _ in header]
    for lineno, row in enumerate(rows, start=2):
        if len(row) != len(header):
            raise TelemetryError(
                f"{path}: row {lineno} has {len(row)} fields, the header {len(header)}"
            )
        for i, cell in enumerate(row):
            cells[i].append(cell.strip())
    out: dict[str, Array] = {}
    for name, col in zip(header, cells, strict=True):
        out[name] = _convert(path, name, col)
    n = len(cells[0]) if cells else 0
    for name in _OPTIONAL:
        if name not in out:
            out[name] = np.zeros(n, np.int64) if name in INT_COLUMNS else np.full(n, math.nan)
    out["e_y"] = out["y_K"] - out["y_Kd"]
    out["e_x"] = out["x_K"] - out["x_Kd"]
    ordered = {c: out[c] for c in COLUMNS}
    ordered.update({c: v for c, v in out.items() if c not in ordered})
    return ordered


def _convert(path: Path, name: str, col: list[str]) -> Array:
    if name in INT_COLUMNS:
        try:
            return np.array([int(c) for c in col], dtype=np.int64)
        except ValueError:
            bad = next(i for i, c in enumerate(col) if not _parses(c, int))
            raise TelemetryError(
                f"{path}: row {bad + 2}, column {name}: not an integer: {col[bad]!r}"
            ) from None
    try:
        return np.array([float(c) if c else math.nan for c in col], dtype=np.float64)
    except ValueError:
        bad = next(i for i, c in enumerate(col) if c and not _parses(c, float))
        raise TelemetryError(
            f"{path}: row {bad + 2}, column {name}: not a number: {col[bad]!r}"
        ) from None


def _parses(s: str, kind: type[int] | type[float]) -> bool:
    """Whether ``kind(s)`` accepts the text ``s``."""
    try:
        kind(s)
    except ValueError:
        return False
    return True


def decode_flags(flags: int) -> list[str]:
    """The names of the fault bits set in one ``flags`` value."""
    return [name for name, bit in FLAGS.items() if flags & bit]


def summary(tel: Mapping[str, Array]) -> dict[str, float]:
    """Figures of a run: cycles, max |e_y| / |e_x| while tracking [m], wake-up
    lateness and compute time p50/p99/max [us], deadline misses."""
    tracking = np.asarray(tel["k"]) >= 0
    lat = np.asarray(tel["lateness_ns"], dtype=np.float64) / 1e3
    comp = np.asarray(tel["compute_ns"], dtype=np.float64) / 1e3

    def amax(a: Array) -> float:
        a = np.asarray(a)[tracking]
        a = a[np.isfinite(a)]
        return float(np.max(np.abs(a))) if a.size else math.nan

    def q(a: Array, p: float) -> float:
        return float(np.percentile(a, p)) if a.size else math.nan

    return {
        "cycles": float(len(tel["cycle"])),
        "max_abs_e_y": amax(tel["e_y"]),
        "max_abs_e_x": amax(tel["e_x"]),
        "lateness_p50_us": q(lat, 50),
        "lateness_p99_us": q(lat, 99),
        "lateness_max_us": float(lat.max()) if lat.size else math.nan,
        "compute_p50_us": q(comp, 50),
        "compute_p99_us": q(comp, 99),
        "compute_max_us": float(comp.max()) if comp.size else math.nan,
        "deadline_misses": float(np.sum(tel["missed"])),
    }


# ---- plots ---------------------------------------------------------------------------------


def plot_telemetry(
    log: Mapping[str, Array] | str | os.PathLike[str],
    out: str | os.PathLike[str] = ".",
    *,
    prefix: str = "telemetry",
) -> list[Path]:
    """Draw a telemetry log (a path or the dict of :func:`read_telemetry`) to
    PNG files in ``out``; returns their paths:

    - ``<prefix>_positions.png``: desired vs actual y_K, x_K and the carriage y_S;
    - ``<prefix>_errors.png``: e_y and e_x [mm];
    - ``<prefix>_bending.png``: v_1 and the controller's estimate v_1_hat [mm], and the rate;
    - ``<prefix>_commands.png``: v_S (and u_d), v_K [m/s], with the daemon state;
    - ``<prefix>_timing.png``: wake-up lateness and compute time [us] over time and
      as histograms, with the deadline misses.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tel = read_telemetry(log) if isinstance(log, str | os.PathLike) else log
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t = np.asarray(tel["t"], dtype=np.float64)
    paths: list[Path] = []

    def save(fig: Any, name: str) -> None:
        fig.tight_layout()
        p = out / f"{prefix}_{name}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)

    fig, ax = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    ax[0].plot(t, tel["y_Kd"], "k--", label="$y_{Kd}$ desired")
    ax[0].plot(t, tel["y_K"], label="$y_K$ cage")
    ax[0].plot(t, tel["y_S"], alpha=0.6, label="$y_S$ carriage")
    ax[0].set_ylabel("horizontal position [m]")
    ax[1].plot(t, tel["x_Kd"], "k--", label="$x_{Kd}$ desired")
    ax[1].plot(t, tel["x_K"], label="$x_K$ cage")
    ax[1].set_ylabel("vertical position [m]")
    _finish(ax, "rackfeederd: desired vs actual positions")
    save(fig, "positions")

    fig, ax = plt.subplots(2, 1, figsize=(10, 5), sharex=True)
    ax[0].plot(t, 1e3 * np.asarray(tel["e_y"]))
    ax[0].set_ylabel("$e_y = y_K - y_{Kd}$ [mm]")
    ax[1].plot(t, 1e3 * np.asarray(tel["e_x"]))
    ax[1].set_ylabel("$e_x = x_K - x_{Kd}$ [mm]")
    _finish(ax, "tracking errors", legend=False)
    save(fig, "errors")

    fig, ax = plt.subplots(2, 1, figsize=(10, 5), sharex=True)
    ax[0].plot(t, 1e3 * np.asarray(tel["v_1"]), label="$v_1$ (actual)")
    ax[0].plot(t, 1e3 * np.asarray(tel["v_1_hat"]), "--", label=r"$\hat v_1$ (controller)")
    ax[0].set_ylabel("tip deflection [mm]")
    ax[1].plot(t, np.asarray(tel["v_1_dot_hat"]), label=r"$\hat{\dot v}_1$")
    ax[1].plot(t, np.asarray(tel["y_S_dot_hat"]), label=r"$\hat{\dot y}_S$")
    ax[1].set_ylabel("estimated rates [m/s]")
    _finish(ax, "bending and the controller's estimate")
    save(fig, "bending")

    fig, ax = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    ax[0].plot(t, tel["v_S"], label="$v_S$ sent")
    ax[0].plot(t, tel["u_d"], "k--", alpha=0.6, label="$u_d$ feedforward")
    ax[0].set_ylabel("carriage [m/s]")
    ax[1].plot(t, tel["v_K"], label="$v_K$ sent")
    ax[1].set_ylabel("cage [m/s]")
    ax[2].step(t, tel["state"], where="post")
    ax[2].set_yticks(list(STATES), list(STATES.values()))
    ax[2].set_ylabel("state")
    _finish(ax, "commands")
    save(fig, "commands")

    lat = np.asarray(tel["lateness_ns"], dtype=np.float64) / 1e3
    comp = np.asarray(tel["compute_ns"], dtype=np.float64) / 1e3
    missed = np.asarray(tel["missed"])
    fig, ax = plt.subplots(2, 2, figsize=(11, 6), gridspec_kw={"width_ratios": [3, 1]})
    ax[0, 0].plot(t, lat, lw=0.6)
    if np.any(missed > 0):
        ax[0, 0].plot(t[missed > 0], lat[missed > 0], "rx", label="deadline missed before")
        ax[0, 0].legend()
    ax[0, 0].set_ylabel("wake-up lateness [us]")
    ax[1, 0].plot(t, comp, lw=0.6)
    ax[1, 0].set_ylabel("compute time [us]")
    ax[1, 0].set_xlabel("t [s]")
    for a, v, name in ((ax[0, 1], lat, "lateness"), (ax[1, 1], comp, "compute")):
        if v.size:
            a.hist(v, bins=60, log=True)
            p50, p99 = np.percentile(v, [50, 99])
            a.set_title(f"{name}: p50 {p50:.1f}, p99 {p99:.1f}, max {v.max():.1f} us", fontsize=8)
        a.set_xlabel("us")
    for a in ax.flat:
        a.grid(True, alpha=0.3)
    fig.suptitle(f"timing ({int(missed.sum())} deadline misses)")
    save(fig, "timing")
    return paths


def _finish(ax: Any, title: str, legend: bool = True) -> None:
    for a in ax:
        a.grid(True, alpha=0.3)
        if legend and a.get_legend_handles_labels()[0]:
            a.legend(loc="best", fontsize=8)
    ax[-1].set_xlabel("t [s]")
    ax[0].set_title(title)


# ---- command line ------------------------------------------------------------------------------


def _cmd_plot_log(args: argparse.Namespace) -> int:
    tel = read_telemetry(args.log)
    paths = plot_telemetry(tel, args.out, prefix=Path(args.log).stem)
    s = summary(tel)
    print(
        f"{args.log}: {int(s['cycles'])} cycles, max |e_y| {1e3 * s['max_abs_e_y']:.3f} mm, "
        f"max |e_x| {1e3 * s['max_abs_e_x']:.3f} mm; lateness p50/p99/max "
        f"{s['lateness_p50_us']:.1f}/{s['lateness_p99_us']:.1f}/{s['lateness_max_us']:.1f} us; "
        f"compute p50/p99/max {s['compute_p50_us']:.1f}/{s['compute_p99_us']:.1f}/"
        f"{s['compute_max_us']:.1f} us; {int(s['deadline_misses'])} deadline misses"
    )
    for p in paths:
        print(f"wrote {p}")
    return 0


def add_cli_parser(sub: Any) -> None:
    """``rackfeeder plot-log LOG [--out DIR]``."""
    p = sub.add_parser(
        "plot-log",
        help="plot a rackfeederd telemetry CSV (positions, errors, bending, commands, timing)",
    )
    p.add_argument("log", help="telemetry CSV written by rackfeederd (telemetry.path)")
    p.add_argument("--out", default=".", help="output folder for the PNGs (default: .)")
    p.set_defaults(func=_cmd_plot_log)
