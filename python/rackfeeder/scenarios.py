"""Ready-made trajectories.

``paper(p)``: the paper's Fig. 4 scenario for the beam length ``p.l``:
y_K 0 -> 1.5 -> 0 -> 1.5 -> 0 m, x_K 0.25 l -> 0.85 l -> 0.25 l -> 0.85 l -> 0.25 l,
synchronous moves under ``Limits.paper()`` (v_y 2.0, v_x 1.5 m/s, 6 m/s^2, 60 m/s^3),
1.0 s dwell before, between and after the moves.

``industrial(p)``: the same pattern on an aisle of the ``Params.industrial_mast()``
machine: y_K 0 -> 15 -> 0 -> 15 -> 0 m, x_K 0.25 l -> 0.45 l -> ..., under
``Limits.industrial()``, 2 s dwell.

``mixed(p, limits, y_long)``: a long y move (0 -> ``y_long``, x_K 0.25 l -> 0.9 l),
a y-only move at the top of the mast back to y_K = 0 and an x-only move down to
0.25 l, 2 s dwell (the second scenario of the robustness study).
"""

from __future__ import annotations

from typing import Any

from rackfeeder._rackfeeder import (
    LAB_BEAM_LENGTH,
    Limits,
    Trajectory,
    industrial_scenario,
    paper_scenario,
    plan_moves,
)

__all__ = ["LAB_BEAM_LENGTH", "industrial", "mixed", "paper"]

_TS_DEFAULT = 0.003


def paper(p: Any = None, *, ts: float = _TS_DEFAULT) -> Trajectory:
    """The paper scenario sampled at ``ts`` (default 3 ms).

    ``p`` is a ``rackfeeder.Params`` or anything with a beam length attribute
    ``.l`` (m), or a number taken as ``l`` itself; ``None`` uses the lab rig's
    ``LAB_BEAM_LENGTH`` (1.8 m).
    """
    return paper_scenario(_length(p, "paper"), ts)


def industrial(p: Any, *, ts: float = _TS_DEFAULT) -> Trajectory:
    """The industrial scenario for the mast length of ``p`` (as in :func:`paper`)."""
    return industrial_scenario(_length(p, "industrial"), ts)


def mixed(
    p: Any = None,
    *,
    limits: Limits | None = None,
    y_long: float = 3.0,
    dwell: float = 2.0,
    ts: float = _TS_DEFAULT,
) -> Trajectory:
    """Long y move, y-only move at the top of the mast, x-only move.

    Waypoints (y_K, x_K): (0, 0.25 l) -> (``y_long``, 0.9 l) -> (0, 0.9 l) ->
    (0, 0.25 l) m under ``limits`` (default ``Limits.paper()``), ``dwell`` s
    before, between and after the moves. ``p`` as in :func:`paper`.
    """
    length = _length(p, "mixed")
    if not (y_long > 0.0):
        raise ValueError(f"mixed(): y_long must be > 0 m, got {y_long!r}")
    waypoints = [
        [0.0, 0.25 * length],
        [y_long, 0.9 * length],
        [0.0, 0.9 * length],
        [0.0, 0.25 * length],
    ]
    return plan_moves(waypoints, limits if limits is not None else Limits.paper(), dwell, ts)


def _length(p: Any, what: str) -> float:
    """The beam length of ``p``: Params (``.l``), a number, or None (the lab rig)."""
    if p is None:
        length = LAB_BEAM_LENGTH
    elif hasattr(p, "l"):
        length = p.l
    elif isinstance(p, (int, float)) and not isinstance(p, bool):
        length = p
    else:
        raise TypeError(
            f"{what}() expects Params (or an object with a beam length .l) or a number, "
            f"got {type(p).__name__}"
        )
    return float(length)
