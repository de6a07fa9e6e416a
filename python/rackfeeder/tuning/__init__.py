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

from rackfeeder.tuning import criteria, search, study
from rackfeeder.tuning.criteria import *  # noqa: F403
from rackfeeder.tuning.search import *  # noqa: F403
from rackfeeder.tuning.study import *  # noqa: F403

__all__ = criteria.__all__ + search.__all__ + study.__all__
