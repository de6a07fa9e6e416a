"""``rackfeeder compare --peers``: every horizontal law at its best, on one path.

Each row runs inside the Rust control loop with the robust preset's
estimator (three-mode Kalman observer, input-disturbance state, delay
compensation), design model (energy-consistent m22), reference (u_d, x_d,
blended target) and vertical channel (16); only ``controller.law`` and that
law's own knobs differ (:data:`SPACES`).

Tuning is the same for every law: random search with the same number of
candidates (``budget``; the law's defaults are candidate 0) on a training
sample of the mismatch box (:data:`BOX`, noise seed 0), scored by the worst
max |e_y| in motion over that sample (against each row's own plan: the
``zvd`` row follows the ZVD-shaped plan, whose moves arrive later). The
chosen settings are then scored on held-out points (the box's corners plus
fresh interior points, other noise seeds) that no candidate was tuned on. The
feedforward row has no knob.

Output: ``DIR/results.csv``, one row per controller x case x seed x move
with :class:`rackfeeder.results.MoveMetrics` figures (SI units; ``duration`` is
the move time incl. a shaper's ``added_time``) and ``time_to_settled``, and
``DIR/report.md``, the held-out median and worst per controller, the compute
per cycle of every row timed in Rust (:func:`timings`) and, on request, the
fastest plan each row tracks within a threshold (:func:`throughput`), and
``DIR/report.json``, the rest of report.md's data (the command, each row's
candidates, training score and chosen knobs, the training points, timings,
throughput). :func:`load` reads a DIR back; :func:`write_tables` puts its
tables into markdown files between marker comments (README.md,
docs/comparison.md: ``<!-- peers-table:begin -->`` ... ``<!-- peers-table:end -->``
and the names in :data:`BLOCKS`).

The modules: :mod:`~rackfeeder.peers.space` (the rows and their knobs),
:mod:`~rackfeeder.peers.run` (samples, tuning, held-out rows, timings,
throughput), :mod:`~rackfeeder.peers.report` (the folder written and read
back), :mod:`~rackfeeder.peers.tables` (README/docs tables) and
:mod:`~rackfeeder.peers.cli` (the command); every name is re-exported here.
"""

from __future__ import annotations

from rackfeeder.peers.cli import cmd_peers
from rackfeeder.peers.report import (
    SUMMARY,
    LawRecord,
    Report,
    Scored,
    figure,
    load,
    report_markdown,
    summary_table,
    throughput_table,
    write_csv,
    write_report,
)
from rackfeeder.peers.run import (
    MOVE_COLUMNS,
    SPEEDS,
    TIMED,
    Throughput,
    Tuned,
    held_out_rows,
    replanned,
    run_peers,
    samples,
    scaled_limits,
    throughput,
    timings,
    tune,
)
from rackfeeder.peers.space import (
    BOX,
    LAWS,
    PLANT,
    SPACES,
    WEAK_OBSERVER,
    Knob,
    Law,
    base_config,
    candidates,
)
from rackfeeder.peers.tables import (
    BLOCKS,
    COMPACT,
    TABLE_FILES,
    compact_table,
    full_table,
    throughput_block,
    write_tables,
)

__all__ = [
    "cmd_peers",
    "SUMMARY",
    "LawRecord",
    "Report",
    "Scored",
    "figure",
    "load",
    "report_markdown",
    "summary_table",
    "throughput_table",
    "write_csv",
    "write_report",
    "MOVE_COLUMNS",
    "SPEEDS",
    "TIMED",
    "Throughput",
    "Tuned",
    "held_out_rows",
    "replanned",
    "run_peers",
    "samples",
    "scaled_limits",
    "throughput",
    "timings",
    "tune",
    "BOX",
    "LAWS",
    "PLANT",
    "SPACES",
    "WEAK_OBSERVER",
    "Knob",
    "Law",
    "base_config",
    "candidates",
    "BLOCKS",
    "COMPACT",
    "TABLE_FILES",
    "compact_table",
    "full_table",
    "throughput_block",
    "write_tables",
]
