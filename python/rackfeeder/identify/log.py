"""Experiment logs: the :class:`Log` columns, CSV reading and writing."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from rackfeeder._csvio import read_table
from rackfeeder.identify.errors import LogError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

REQUIRED_COLUMNS = ("t", "v_S", "v_K", "y_S", "x_K", "v_1_gauge")
OPTIONAL_COLUMNS = ("t_meas", "segment")
# Accepted under another name when the canonical column is absent (rackfeederd's
# telemetry calls the bending signal v_1).
ALIASES = {"v_1_gauge": ("v_1",)}


@dataclass(frozen=True, eq=False)
class Log:
    """An experiment log (columns documented in docs/identification.md).

    Row k: ``t`` [s] when the commands ``v_S``, ``v_K`` [m/s] of the row
    start to be held (one sample); ``y_S``, ``x_K``, ``v_1_gauge`` [m] the
    measurement available at t; optional ``t_meas`` [s] when that sample was
    taken (gives the measurement delay) and ``segment`` (experiment segment
    id, int). Indexable by column name like a dict."""

    t: FloatArray
    v_S: FloatArray
    v_K: FloatArray
    y_S: FloatArray
    x_K: FloatArray
    v_1_gauge: FloatArray
    t_meas: FloatArray | None = None
    segment: IntArray | None = None

    def __post_init__(self) -> None:
        n = None
        for name in REQUIRED_COLUMNS + OPTIONAL_COLUMNS:
            v = getattr(self, name)
            if v is None:
                continue
            arr = np.asarray(v, dtype=np.float64)
            if arr.ndim != 1:
                raise LogError(f"column {name} must be 1-D, got shape {arr.shape}")
            n = arr.size if n is None else n
            if arr.size != n:
                raise LogError(f"column {name} has {arr.size} rows, expected {n}")
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                raise LogError(
                    f"column {name} has {bad.size} non-finite value(s), first at row {bad[0]} "
                    f"(value {arr[bad[0]]})"
                )
            if name == "segment":
                if np.any(arr != np.round(arr)):
                    raise LogError("column segment must hold integers")
                arr = arr.astype(np.int64)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def from_mapping(cls, cols: Mapping[str, Any], source: str = "log") -> Log:
        """From a mapping of column name -> array; unknown keys are ignored."""
        cols = _resolve_aliases(cols)
        missing = [c for c in REQUIRED_COLUMNS if c not in cols]
        if missing:
            raise LogError(
                f"{source}: missing required column(s) {', '.join(missing)} "
                f"(have: {', '.join(map(str, cols)) or 'none'})"
            )
        kw = {c: cols[c] for c in REQUIRED_COLUMNS + OPTIONAL_COLUMNS if c in cols}
        return cls(**kw)

    def __len__(self) -> int:
        return int(self.t.size)

    def __getitem__(self, name: str) -> FloatArray | IntArray:
        if name not in self.columns:
            raise KeyError(name)
        return getattr(self, name)  # type: ignore[no-any-return]

    def __contains__(self, name: object) -> bool:
        return name in self.columns

    @property
    def columns(self) -> tuple[str, ...]:
        """The columns present, in file order."""
        return tuple(c for c in REQUIRED_COLUMNS + OPTIONAL_COLUMNS if getattr(self, c) is not None)

    @property
    def ts(self) -> float:
        """Sample time [s]: the median of the time steps."""
        if self.t.size < 2:
            raise LogError("log too short: fewer than 2 rows")
        return float(np.median(np.diff(self.t)))

    def to_dict(self) -> dict[str, FloatArray | IntArray]:
        return {c: self[c] for c in self.columns}

    def to_csv(self, path: str | os.PathLike[str]) -> None:
        """Write the CSV format of docs/identification.md."""
        cols = self.columns
        data = np.column_stack([self[c] for c in cols])
        fmt = ["%d" if c == "segment" else "%.17g" for c in cols]
        np.savetxt(path, data, fmt=fmt, delimiter=",", header=",".join(cols), comments="")


def read_log(path: str | os.PathLike[str]) -> Log:
    """Read a log CSV: a header line with column names, one row per sample.

    Lines starting with ``#`` are comments. The columns of
    :data:`REQUIRED_COLUMNS` must be present (a :class:`LogError` names the
    missing ones), ``t_meas`` and ``segment`` are used if present, any other
    column (e.g. more daemon telemetry) is ignored."""
    path = Path(path)
    header, rows = read_table(path, LogError)
    found = _resolve_aliases({h: i for i, h in enumerate(header)})
    missing = [c for c in REQUIRED_COLUMNS if c not in found]
    if missing:
        raise LogError(
            f"{path}: missing required column(s) {', '.join(missing)} (have: {', '.join(header)})"
        )
    wanted = {c: found[c] for c in REQUIRED_COLUMNS + OPTIONAL_COLUMNS if c in found}
    data: dict[str, list[float]] = {c: [] for c in wanted}
    for lineno, row in enumerate(rows, start=2):
        if len(row) < len(header):
            raise LogError(f"{path}: row {lineno} has {len(row)} fields, header {len(header)}")
        for c, i in wanted.items():
            cell = row[i].strip()
            try:
                data[c].append(float(cell) if cell else math.nan)
            except ValueError:
                raise LogError(
                    f"{path}: row {lineno}, column {c}: not a number: {cell!r}"
                ) from None
    try:
        return Log(**{c: np.asarray(v) for c, v in data.items()})
    except LogError as e:
        raise LogError(f"{path}: {e}") from None


def _resolve_aliases(cols: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(cols)
    for canon, alts in ALIASES.items():
        if canon not in out:
            for a in alts:
                if a in out:
                    out[canon] = out[a]
                    break
    return out


def as_log(log: Log | Mapping[str, Any] | str | os.PathLike[str]) -> Log:
    """A :class:`Log` from a Log, a mapping of columns or a CSV path."""
    if isinstance(log, Log):
        return log
    if isinstance(log, str | os.PathLike):
        return read_log(log)
    if isinstance(log, Mapping):
        return Log.from_mapping(log)
    raise TypeError(f"expected a Log, a mapping of columns or a path, got {type(log).__name__}")


def runs(log: Log, ts: float) -> list[tuple[int, int]]:
    """Contiguous runs [i0, i1): split where the time step is not ts (1 %)."""
    dt = np.diff(log.t)
    cuts = np.flatnonzero(np.abs(dt - ts) > 0.01 * ts) + 1
    edges = [0, *cuts.tolist(), len(log)]
    return [(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]
