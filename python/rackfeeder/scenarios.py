"""Ready-made trajectories.

``paper(p)``: the paper's Fig. 4 scenario for the beam length ``p.l``:
y_K 0 -> 1.5 -> 0 -> 1.5 -> 0 m, x_K 0.25 l -> 0.85 l -> 0.25 l -> 0.85 l -> 0.25 l,
synchronous moves under ``Limits.paper()`` (v_y 2.0, v_x 1.5 m/s, 6 m/s^2, 60 m/s^3),
1.0 s dwell before, between and after the moves.
"""

from __future__ import annotations

from typing import Any

from rackfeeder._rackfeeder import LAB_BEAM_LENGTH, Trajectory, paper_scenario

__all__ = ["LAB_BEAM_LENGTH", "paper"]

_TS_DEFAULT = 0.003


def paper(p: Any = None, *, ts: float = _TS_DEFAULT) -> Trajectory:
    """The paper scenario sampled at ``ts`` (default 3 ms).

    ``p`` is a ``rackfeeder.Params`` or anything with a beam length attribute
    ``.l`` (m), or a number taken as ``l`` itself; ``None`` uses the lab rig's
    ``LAB_BEAM_LENGTH`` (1.8 m).
    """
    if p is None:
        length = LAB_BEAM_LENGTH
    elif hasattr(p, "l"):
        length = p.l
    elif isinstance(p, (int, float)) and not isinstance(p, bool):
        length = p
    else:
        raise TypeError(
            f"paper() expects Params (or an object with a beam length .l) or a number, "
            f"got {type(p).__name__}"
        )
    return paper_scenario(float(length), ts)
