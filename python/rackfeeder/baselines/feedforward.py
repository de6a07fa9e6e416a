"""Baseline 1: feedforward only.

v_S = u_d(k) (48) at the planned kappa, no feedback on the horizontal axis;
v_K from eq. (16) with the measured cage height (as in every baseline).
"""

from __future__ import annotations

from rackfeeder._rackfeeder import Measurement, Params
from rackfeeder.baselines.common import V_MAX, Reference, clamp, vertical_command


class FeedforwardOnly:
    """Open-loop horizontal axis: the paper's feedforward u_d alone."""

    name = "feedforward only"

    def __init__(self, p: Params, ref: Reference) -> None:
        self.p = p
        self.ref = ref

    def command(self, k: int, meas: Measurement) -> tuple[float, float]:
        k = min(k, self.ref.samples - 1)
        v_S = self.ref.u_d[k]
        v_K = vertical_command(self.ref, k, meas.x_K, self.p.T_1x)
        return clamp(v_S, V_MAX[0]), clamp(v_K, V_MAX[1])
