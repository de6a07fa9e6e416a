"""``rf.sweep``: many closed-loop runs on all local cores or a Ray cluster.

>>> import rackfeeder as rf
>>> p = rf.Params.lab_rig()
>>> cases = rf.sweep.box(p, {"m_K": (0.75, 2.0), "E": (0.95, 1.05)}, samples=20, seeds=3)
>>> table = rf.sweep.run(cases)                       # doctest: +SKIP
>>> rf.sweep.write_parquet(table, "sweep.parquet")    # doctest: +SKIP

:func:`box` and :func:`grid` build :class:`Case` values; :func:`run` runs them
(``backend="serial" | "processes" | "ray"``) into a pyarrow table with one row
per case (:mod:`rackfeeder.sweep.table` lists the columns). See docs/sweep.md.
"""

from rackfeeder.sweep.cases import SCENARIOS, Case, box, grid
from rackfeeder.sweep.runner import BACKENDS, run, run_case
from rackfeeder.sweep.table import (
    METRIC_COLUMNS,
    moves_table,
    read_parquet,
    tables_equal,
    write_parquet,
)

__all__ = [
    "BACKENDS",
    "METRIC_COLUMNS",
    "SCENARIOS",
    "Case",
    "box",
    "grid",
    "moves_table",
    "read_parquet",
    "run",
    "run_case",
    "tables_equal",
    "write_parquet",
]
