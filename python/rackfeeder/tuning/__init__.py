"""Robust tuning and the box study: one controller configuration for a machine.

>>> import rackfeeder as rf
>>> p = rf.Params.lab_rig()
>>> res = rf.tune(p, rf.tuning.ISSUE_BOX, budget=8)       # doctest: +SKIP
>>> res.held_out_summary()["passes"]                        # doctest: +SKIP
>>> res.write_toml("tuned.toml")                            # doctest: +SKIP

:func:`tune` searches M, eta and mu (optionally the observer noise) on a
training sample of the box and reports the held-out figures (:mod:`rackfeeder.tuning.search`);
:mod:`rackfeeder.tuning.study` runs one configuration over a box;
:mod:`rackfeeder.tuning.criteria` holds the acceptance bounds. See
docs/robustness.md.
"""

from rackfeeder.tuning.criteria import Bounds, Verdict, static_deflection, verdict
from rackfeeder.tuning.search import OBSERVER_NOISE, Candidate, TuneResult, tune
from rackfeeder.tuning.study import (
    ISSUE_BOX,
    RIG_PLANT,
    DisturbanceRun,
    Run,
    disturbance_settling,
    evaluate,
    fig8,
    held_out_points,
    machine_controller,
    machine_scenarios,
    points,
    summary,
)

__all__ = [
    "ISSUE_BOX",
    "OBSERVER_NOISE",
    "RIG_PLANT",
    "Bounds",
    "Candidate",
    "DisturbanceRun",
    "Run",
    "TuneResult",
    "Verdict",
    "disturbance_settling",
    "evaluate",
    "fig8",
    "held_out_points",
    "machine_controller",
    "machine_scenarios",
    "points",
    "static_deflection",
    "summary",
    "tune",
    "verdict",
]
