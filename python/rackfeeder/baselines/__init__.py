"""Baseline controllers for ``rackfeeder compare`` (Python, stepping ``rf.Plant``).

- :class:`FeedforwardOnly` (baseline 1), :class:`GainScheduledLqr` (4),
  :class:`ZvdShaperP` (5), :class:`OsqpMpc` (6, needs ``osqp``);
- :class:`KalmanFilter`: the numpy delay-compensated Kalman filter of 4 and 6;
- :class:`Reference`: u_d (48) and x_d (53) per sample, as the Rust controller.

Each has ``command(k, meas) -> (v_S, v_K)``; see :mod:`rackfeeder.compare`.
"""

from rackfeeder.baselines.common import V_MAX, KalmanFilter, Reference, vertical_command
from rackfeeder.baselines.feedforward import FeedforwardOnly
from rackfeeder.baselines.lqr import GainScheduledLqr, LqrDesign, LqrWeights, design_lqr
from rackfeeder.baselines.qp_mpc import OsqpMpc, condensed
from rackfeeder.baselines.zvd import ZvdShaperP, zvd_shaper

__all__ = [
    "V_MAX",
    "FeedforwardOnly",
    "GainScheduledLqr",
    "KalmanFilter",
    "LqrDesign",
    "LqrWeights",
    "OsqpMpc",
    "Reference",
    "ZvdShaperP",
    "condensed",
    "design_lqr",
    "vertical_command",
    "zvd_shaper",
]
