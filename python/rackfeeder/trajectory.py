"""Trajectory planning: synchronous, 4x continuously differentiable rest-to-rest moves.

The planning runs in Rust (``rf-traj``); this module gathers its Python API.

Each move follows the degree-9 rest-to-rest polynomial
``s(tau) = 126 tau^5 - 420 tau^6 + 540 tau^7 - 315 tau^8 + 70 tau^9``
(derivatives 1-4 zero at both ends), time-scaled to the shortest duration that
meets the per-axis limits on |velocity|, |acceleration| and |jerk|; both axes
start and stop together. See ``docs/trajectory.md``.

>>> import rackfeeder as rf
>>> traj = rf.plan_moves([(0.0, 0.45), (1.5, 1.53)], limits=rf.Limits(), dwell=1.0)
>>> traj.y.shape[1], traj.x.shape[1]
(6, 3)
>>> round(traj.moves[0].duration, 6), traj.moves[0].binding
(1.845703, 'v_y')
"""

from __future__ import annotations

from rackfeeder._rackfeeder import (
    LAB_BEAM_LENGTH,
    SHAPE_COEFFS,
    SHAPE_PEAKS,
    TRAJECTORY_CSV_COLUMNS,
    Limits,
    Move,
    Trajectory,
    min_move_time,
    paper_scenario,
    plan_moves,
    read_trajectory_csv,
    shape_eval,
    trajectory_from_csv_string,
)

__all__ = [
    "LAB_BEAM_LENGTH",
    "SHAPE_COEFFS",
    "SHAPE_PEAKS",
    "TRAJECTORY_CSV_COLUMNS",
    "Limits",
    "Move",
    "Trajectory",
    "min_move_time",
    "paper_scenario",
    "plan_moves",
    "read_trajectory_csv",
    "shape_eval",
    "trajectory_from_csv_string",
]
