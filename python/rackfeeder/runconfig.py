"""``rackfeeder simulate --config FILE``: a run described in the daemon's config schema.

One run-file format: the file ``rackfeederd --config FILE`` reads (docs/daemon.md). Its
``[params]``, ``[plant_params]``, ``[trajectory]``, ``[controller]`` (with ``preset``) and
``[plant]`` are read by the daemon's own parser in Rust, and ``rf.simulate`` runs exactly
what the daemon's sim backend would (the sampling time is ``rt.period_us``; the daemon-only
sections are checked by the daemon).

```toml
[params]                 # file = "rig.toml" and/or inline overrides of lab_rig
[plant_params]           # the plant's own parameters (model mismatch), like [params]
m_K = 7.5
[trajectory]
source = "paper"         # paper | waypoints | csv
[controller]             # the fields of rackfeeder.ControllerConfig
preset = "robust"
[plant]                  # the fields of rackfeeder.PlantConfig
kind = "truth"
noise = true
delay_steps = 1
```
Unknown keys are errors naming the key.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import rackfeeder as rf
from rackfeeder._rackfeeder import _load_run_config


def load_run(path: str | Path, text: str | None = None) -> dict[str, Any]:
    """The run of the config file at ``path``: the keyword arguments of ``rf.simulate``
    (``traj``, ``params``, ``plant_params``, ``controller``, ``plant``). ``text``, if
    given, is used instead of the file's content (relative paths and error messages
    still refer to ``path``)."""
    raw = _load_run_config(str(path), text)
    plant: dict[str, Any] = {
        k: tuple(v) if isinstance(v, list) else v for k, v in raw["plant"].items()
    }
    return {
        "traj": raw["trajectory"],
        "params": raw["params"],
        "plant_params": raw["plant_params"],
        "controller": rf.ControllerConfig.from_dict(raw["controller"]),
        "plant": rf.PlantConfig(**plant),
    }


def run_from_toml(path: str | Path) -> rf.SimResult:
    """Loads the config file at ``path`` and simulates its run."""
    return rf.simulate(**load_run(path))
