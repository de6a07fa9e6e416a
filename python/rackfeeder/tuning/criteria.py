"""The acceptance bounds of the robustness study and the verdict on one run.

The lab rig's bounds (truth plant, rig noise, one-sample delay, nominal
design parameters, payload not told):

- max |e_y| <= 4.0 mm in the first move and <= 2.0 mm in every later move;
- max |e_y| <= 0.05 mm at rest, from 0.5 s after arrival;
- max |e_x| <= 1.0 mm; bounded: max |e_y| < 20 mm everywhere.

Another machine gets the y bounds scaled by 1.5 x its first-mode static
deflection over the lab rig's (:func:`static_deflection`: the quasi-static
deflection M21 / K22 * a_y at kappa = 0.5 under the scenario's acceleration
limit; 16.8 mm for the lab rig at 6 m/s^2). The e_x bound is kept (the
vertical axis has no elastic mode).

Fig. 8 (the disturbance case): a 10 mm tip deflection at rest at kappa = 0.5
is damped to 5 % within 0.5 s of switching the control on; another machine
gets the deflection scaled by its static deflection and the time by its
first-mode period (kappa = 0.5) over the lab rig's.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

from rackfeeder import model
from rackfeeder._rackfeeder import Limits, Params

__all__ = ["Bounds", "Verdict", "static_deflection", "verdict"]


def static_deflection(p: Params, limits: Limits, kappa: float = 0.5) -> float:
    """First-mode quasi-static deflection [m] at ``kappa`` under the y acceleration limit.

    From eq. (3)-(7): M21 a + K22 v_1 = 0, so |v_1| = M21 / K22 * a_y.
    """
    m, _, k = model.mass_damping_stiffness(p, kappa)
    return float(abs(m[1][0]) / k[1][1] * limits.a_y)


@dataclass(frozen=True)
class Bounds:
    """Acceptance bounds [m] (defaults: the lab rig's)."""

    first_move: float = 4.0e-3
    later_moves: float = 2.0e-3
    rest: float = 0.05e-3
    e_x: float = 1.0e-3
    bounded: float = 20.0e-3
    #: Fig. 8: the initial deflection [m] and the time [s] within which the first
    #: Ritz coordinate stays inside 5 % of it after switch-on.
    fig8_v_1: float = 10.0e-3
    fig8_settle: float = 0.5

    @staticmethod
    def for_machine(p: Params, limits: Limits) -> Bounds:
        """The lab rig's bounds with the y figures scaled to machine ``p`` (see the
        module); the lab rig itself under the paper's limits keeps them, and no
        machine gets tighter ones."""
        lab = Bounds()
        if p == Params.lab_rig() and limits == Limits.paper():
            return lab
        s = 1.5 * static_deflection(p, limits) / static_deflection(Params.lab_rig(), Limits.paper())
        if not s > 1.0:
            return lab
        period = model.first_mode(Params.lab_rig(), 0.5)[0] / model.first_mode(p, 0.5)[0]
        return replace(
            lab,
            first_move=s * lab.first_move,
            later_moves=s * lab.later_moves,
            rest=s * lab.rest,
            bounded=s * lab.bounded,
            fig8_v_1=s / 1.5 * lab.fig8_v_1,
            fig8_settle=max(1.0, period) * lab.fig8_settle,
        )


@dataclass(frozen=True)
class Verdict:
    """The figures of one run against :class:`Bounds` ([m]; ``score`` <= 1 passes)."""

    first_move: float
    later_moves: float
    rest: float
    e_x: float
    motion: float
    score: float
    passes: bool
    bounded: bool


def _finite_max(values: Sequence[float]) -> float:
    if not values:
        return 0.0
    out = 0.0
    for v in values:
        if v is None or not math.isfinite(v):
            return math.inf
        out = max(out, v)
    return out


def verdict(row: Mapping[str, Any], bounds: Bounds) -> Verdict:
    """The verdict on one row of an ``rf.sweep.run`` table (a failed run scores ``inf``)."""
    moves = row.get("moves") or []
    if row.get("error") is not None or not moves:
        inf = math.inf
        return Verdict(inf, inf, inf, inf, inf, inf, False, False)
    e_first = _finite_max([moves[0]["max_abs_e_y"]])
    e_later = _finite_max([m["max_abs_e_y"] for m in moves[1:]])
    rest = _finite_max([m["max_abs_e_y_rest"] for m in moves])
    e_x = _finite_max([row["max_abs_e_x"]])
    motion = _finite_max([row["max_abs_e_y_motion"]])
    score = max(
        e_first / bounds.first_move,
        e_later / bounds.later_moves if len(moves) > 1 else 0.0,
        rest / bounds.rest,
        e_x / bounds.e_x,
    )
    bounded = max(motion, _finite_max([row["max_abs_e_y_rest"]])) < bounds.bounded
    return Verdict(e_first, e_later, rest, e_x, motion, score, score <= 1.0, bounded)
