"""The sweep's result table (pyarrow) and its Parquet file.

One row per case, in the order of the cases: ``case_id``, ``scenario``,
``seed``; the case's settings flattened with ``dataclasses.asdict`` as
``controller.<field>`` and ``plant.<field>``; the controller's design
parameters ``params.<name>`` and the plant's ``plant_params.<name>``; the
swept factors ``factor.<name>``; the run's metrics (one column per field of
:class:`rackfeeder.results.Metrics`, SI units); ``saturated``, ``n_samples``;
``moves``, a list of structs with the fields of
:class:`rackfeeder.results.MoveMetrics`; ``error`` (null, or the exception of
a case that failed; its metrics are then null).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from rackfeeder.results import Metrics, MoveMetrics

#: Key of the sweep's own entry in the Parquet file's key-value metadata.
METADATA_KEY = b"rackfeeder.sweep"

METRIC_COLUMNS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(Metrics))
MOVE_TYPE = pa.list_(
    pa.struct(
        [
            pa.field(f.name, pa.int64() if f.name == "index" else pa.float64())
            for f in dataclasses.fields(MoveMetrics)
        ]
    )
)
_TYPED: dict[str, pa.DataType] = {
    **dict.fromkeys(METRIC_COLUMNS, pa.float64()),
    "case_id": pa.int64(),
    "seed": pa.int64(),
    "scenario": pa.string(),
    "saturated": pa.int64(),
    "n_samples": pa.int64(),
    "moves": MOVE_TYPE,
    "error": pa.string(),
}


_SETTINGS_PREFIXES = ("controller", "plant", "params", "plant_params", "factor", "scenario", "seed")


def flatten(prefix: str, values: Mapping[str, Any]) -> dict[str, Any]:
    """``{"<prefix>.<key>": value}``; nested mappings (settings inside settings)
    as ``<prefix>.<key>.<subkey>``, tuples as lists (list columns)."""
    out: dict[str, Any] = {}
    for k, v in values.items():
        if isinstance(v, Mapping):
            out.update(flatten(f"{prefix}.{k}", v))
        else:
            out[f"{prefix}.{k}"] = list(v) if isinstance(v, tuple) else v
    return out


def to_table(rows: Sequence[Mapping[str, Any]]) -> pa.Table:
    """The table of ``rows`` (dicts of one case each), columns in first-seen order."""
    names: dict[str, None] = {}
    for r in rows:
        names.update(dict.fromkeys(r))
    columns = {}
    for name in names:
        values = [r.get(name) for r in rows]
        columns[name] = pa.array(values, type=_TYPED.get(name))
    return pa.table(columns)


def moves_table(table: pa.Table) -> pa.Table:
    """One row per move of every case: ``case_id``, ``seed``, the factors and
    the move's figures (``move`` = its index in the plan)."""
    keep = ["case_id", "seed"] + [c for c in table.column_names if c.startswith("factor.")]
    rows = []
    for r in table.select([*keep, "moves"]).to_pylist():
        for m in r["moves"] or []:
            rows.append({**{k: r[k] for k in keep}, "move": m["index"], **m})
    for r in rows:
        del r["index"]
    return pa.Table.from_pylist(rows) if rows else pa.table({k: [] for k in keep})


def write_parquet(table: pa.Table, path: str | Path, info: Mapping[str, Any] | None = None) -> Path:
    """Writes ``table`` to ``path`` with ``info`` (JSON) in the file's metadata.

    Every case's settings are columns of the table; the metadata names them
    (``settings_columns``) and holds the rackfeeder version and ``info``
    (what is common, e.g. the sweep file's text).
    """
    from rackfeeder import __version__

    path = Path(path)
    meta = dict(table.schema.metadata or {})
    settings = [c for c in table.column_names if c.split(".")[0] in _SETTINGS_PREFIXES]
    doc = {"rackfeeder_version": __version__, "settings_columns": settings, **dict(info or {})}
    meta[METADATA_KEY] = json.dumps(doc, sort_keys=True, default=str).encode()
    pq.write_table(table.replace_schema_metadata(meta), path)
    return path


def read_parquet(path: str | Path) -> tuple[pa.Table, dict[str, Any]]:
    """The table and the ``info`` of a file written by :func:`write_parquet`."""
    table = pq.read_table(path)
    raw = (table.schema.metadata or {}).get(METADATA_KEY)
    info = json.loads(raw) if raw else {}
    return table.replace_schema_metadata(None), info


def tables_equal(a: pa.Table, b: pa.Table) -> bool:
    """Whether two result tables hold the same columns and values (NaN equal to NaN)."""
    if a.column_names != b.column_names or a.schema != b.schema:
        return False

    def same(x: Any, y: Any) -> bool:
        if isinstance(x, float) and isinstance(y, float):
            return x == y or (math.isnan(x) and math.isnan(y))
        if isinstance(x, dict) and isinstance(y, dict):
            return x.keys() == y.keys() and all(same(x[k], y[k]) for k in x)
        if isinstance(x, list) and isinstance(y, list):
            return len(x) == len(y) and all(same(u, v) for u, v in zip(x, y, strict=True))
        return bool(x == y)

    return same(a.to_pylist(), b.to_pylist())
